// The writer tags behind host.authority (dds/writer_tags.h): what an earmag
// writer announces, what is read back from any user_data, and the lookup.
#include "dds/writer_tags.h"

#include <gtest/gtest.h>

namespace earmag::dds {
namespace {

TEST(WriterTags, AnEarmagWritersUserDataGivesItsTagBack) {
  EXPECT_EQ(tag_from_user_data(writer_user_data("offset_fit")), "offset_fit");
  EXPECT_EQ(tag_from_user_data(writer_user_data("host:gateway")), "host:gateway");
}

TEST(WriterTags, AnythingElseIsNoTag) {
  EXPECT_EQ(tag_from_user_data({}), "");
  const std::string other = "some vendor's data";
  EXPECT_EQ(tag_from_user_data(std::vector<uint8_t>(other.begin(), other.end())), "");
  const std::string bare = "earmag.writer:";  // the prefix alone names nobody
  EXPECT_EQ(tag_from_user_data(std::vector<uint8_t>(bare.begin(), bare.end())), "");
  const std::string huge = "earmag.writer:" + std::string(1000, 'x');
  EXPECT_EQ(tag_from_user_data(std::vector<uint8_t>(huge.begin(), huge.end())), "");
}

TEST(WriterTags, LookupSaysForeignOrUndiscovered) {
  WriterTags tags;
  WriterKey a{}, b{}, c{};
  a[15] = 1;
  b[15] = 2;
  c[15] = 3;
  tags.set(a, "offset_fit");
  tags.set(b, "");  // a writer without a tag
  EXPECT_EQ(tags.find(a), "offset_fit");
  EXPECT_EQ(tags.find(b), kForeignWriter);
  EXPECT_EQ(tags.find(c), kUndiscoveredWriter);
  tags.erase(a);
  EXPECT_EQ(tags.find(a), kUndiscoveredWriter);
}

}  // namespace
}  // namespace earmag::dds
