// Option parsing and validation: the values the protocol cannot use are
// refused with a message naming the option.
#include "broad/import_options.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace earmag::broad {
namespace {

using ::testing::HasSubstr;

TEST(ImportOptions, DefaultsAreTheProtocols) {
  const ImportOptions o;
  EXPECT_EQ(o.offset_ut, Eigen::Vector3d(18.0, -25.0, 12.0));
  EXPECT_EQ(o.scale, Eigen::Vector3d::Ones());
  EXPECT_EQ(o.first_s, 5.0);
  EXPECT_EQ(o.every_s, 15.0);
  EXPECT_EQ(o.phone_noise_deg, 1.0);
  EXPECT_EQ(o.device_id(), "u0/left");
  EXPECT_EQ(o.head_id(), "u0/head");
  EXPECT_EQ(format_utc(o.start_ns), "2026-01-01T00:00:00Z");
  EXPECT_TRUE(validate(o).ok());
  EXPECT_EQ(soft_scale(), Eigen::Vector3d(1.04, 0.97, 1.00));
}

TEST(ImportOptions, Vector3) {
  auto v = parse_vector3("18,-25,12.5", "--offset");
  ASSERT_TRUE(v);
  EXPECT_EQ(*v, Eigen::Vector3d(18, -25, 12.5));
  for (const char* bad : {"", "1,2", "1,2,3,4", "a,b,c", "1,,3", "nan,0,0", "1, 2,3", "1;2;3", "1,2,3,"}) {
    auto r = parse_vector3(bad, "--offset");
    ASSERT_FALSE(r) << "'" << bad << "'";
    EXPECT_EQ(r.error().message, "--offset wants X,Y,Z (three finite numbers), got '" + std::string(bad) + "'");
  }
}

TEST(ImportOptions, UtcTimes) {
  EXPECT_EQ(*parse_utc_ns("2026-01-01T00:00:00Z"), kDefaultStartNs);
  EXPECT_EQ(*parse_utc_ns("1970-01-01T00:00:00Z"), 0);
  EXPECT_EQ(*parse_utc_ns("2026-01-01T00:00:00.5Z"), kDefaultStartNs + 500'000'000);
  EXPECT_EQ(*parse_utc_ns("2024-02-29T12:34:56.000000001Z"), 1709210096'000'000'001LL);
  EXPECT_EQ(format_utc(1709210096'000'000'001LL), "2024-02-29T12:34:56.000000001Z");
  EXPECT_EQ(format_utc(*parse_utc_ns("2026-12-13T07:55:18Z")), "2026-12-13T07:55:18Z");
  for (const char* bad : {"2026-01-01", "2026-01-01 00:00:00Z", "2026-01-01T00:00:00", "2026-1-01T00:00:00Z",
                          "2026-01-01T00:00:00.Z", "2026-01-01T00:00:00.1234567890Z"}) {
    auto r = parse_utc_ns(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_THAT(r.error().message, HasSubstr("--start wants a UTC time")) << bad;
  }
  for (const char* bad : {"2025-02-29T00:00:00Z", "2026-13-01T00:00:00Z", "2026-01-01T24:00:00Z",
                          "2026-04-31T00:00:00Z"}) {
    auto r = parse_utc_ns(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_THAT(r.error().message, HasSubstr("not a valid date and time")) << bad;
  }
  EXPECT_THAT(parse_utc_ns("1969-12-31T23:59:59Z").error().message, HasSubstr("outside 1970-2200"));
}

TEST(ImportOptions, BadValuesAreRefusedNamingTheOption) {
  struct Case {
    void (*change)(ImportOptions&);
    const char* message;
  };
  const Case cases[] = {
      {[](ImportOptions& o) { o.every_s = 0; }, "--every must be a positive number of seconds, got 0"},
      {[](ImportOptions& o) { o.every_s = -15; }, "--every must be a positive number of seconds, got -15"},
      {[](ImportOptions& o) { o.every_s = 0.3; }, "--every 0.3 is shorter than the 0.5 s unlock window"},
      {[](ImportOptions& o) { o.bad_phone = 1.2; }, "--bad-phone must be a share within 0..1, got 1.2"},
      {[](ImportOptions& o) { o.bad_phone = -0.1; }, "--bad-phone must be a share within 0..1, got -0.1"},
      {[](ImportOptions& o) { o.phone_noise_deg = -1; }, "--phone-noise must be a 1-sigma in degrees"},
      {[](ImportOptions& o) { o.first_s = -5; }, "--first must be a number of seconds >= 0, got -5"},
      {[](ImportOptions& o) { o.scale.y() = 0; }, "--scale must be three positive numbers, got 1,0,1"},
      {[](ImportOptions& o) { o.user = "u/0"; }, "--user 'u/0' is not a user id"},
      {[](ImportOptions& o) { o.user = ""; }, "--user '' is not a user id"},
      {[](ImportOptions& o) { o.side = "middle"; }, "--device-side must be left or right, got 'middle'"},
      {[](ImportOptions& o) { o.user = std::string(60, 'u'); }, "is longer than 64 characters"},
  };
  for (const Case& c : cases) {
    ImportOptions o;
    c.change(o);
    const Status s = validate(o);
    ASSERT_FALSE(s.ok()) << c.message;
    EXPECT_THAT(s.message(), HasSubstr(c.message));
  }
  ImportOptions edge;
  edge.every_s = 0.5;
  edge.bad_phone = 1.0;
  edge.phone_noise_deg = 0.0;
  edge.first_s = 0.0;
  edge.side = "right";
  EXPECT_TRUE(validate(edge).ok()) << validate(edge).message();
}

}  // namespace
}  // namespace earmag::broad
