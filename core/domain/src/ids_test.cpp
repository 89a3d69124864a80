// Ids: what is a user and a device, one rule for every stage; and the
// wrap that never publishes 360.
#include "earmag/domain/ids.h"
#include "earmag/domain/units.h"

#include <gtest/gtest.h>

namespace earmag::domain {
namespace {

TEST(Ids, UsersAndDevices) {
  EXPECT_TRUE(is_valid_user_id("u0"));
  EXPECT_TRUE(is_valid_user_id(std::string(64, 'a')));
  EXPECT_FALSE(is_valid_user_id(std::string(65, 'a')));
  EXPECT_FALSE(is_valid_user_id(""));
  EXPECT_FALSE(is_valid_user_id("u 0"));
  EXPECT_FALSE(is_valid_user_id("u0/left"));
  EXPECT_FALSE(is_valid_user_id(std::string("u\x01", 2)));

  EXPECT_TRUE(is_valid_device_id("u0/left"));
  EXPECT_TRUE(is_valid_device_id("u0/right"));
  EXPECT_FALSE(is_valid_device_id("u0/head"));   // ground truth's entity, not a bud
  EXPECT_FALSE(is_valid_device_id("/left"));
  EXPECT_FALSE(is_valid_device_id("u 0/left"));  // the user part follows the user rule
  EXPECT_FALSE(is_valid_device_id("u0/left/x"));
  EXPECT_FALSE(is_valid_device_id(std::string(60, 'a') + "/right"));  // 66 > the IDL's 64

  EXPECT_EQ(user_of_device("u7/right"), "u7");
  EXPECT_FALSE(user_of_device("u7").has_value());
  EXPECT_EQ(side_of_device("u7/left"), Side::kLeft);
  EXPECT_EQ(side_of_device("u7/right"), Side::kRight);
  EXPECT_TRUE(user_matches_device("u7/left", ""));
  EXPECT_TRUE(user_matches_device("u7/left", "u7"));
  EXPECT_FALSE(user_matches_device("u7/left", "u"));
  EXPECT_FALSE(user_matches_device("u77/left", "u7"));
}

TEST(Units, WrapNeverGivesAFloat360) {
  const double w = wrap_360(-1e-9);
  EXPECT_LT(static_cast<float>(w), 360.0f);
  EXPECT_DOUBLE_EQ(angle_diff_deg(10, 350), 20);
  EXPECT_DOUBLE_EQ(angle_diff_deg(350, 10), -20);
  EXPECT_DOUBLE_EQ(angle_diff_deg(0, 180), 180);
  EXPECT_EQ(seconds_to_ns(1.5), 1'500'000'000);
  EXPECT_TRUE(plausible_time(0, 2'000'000'000, 2.0));
  EXPECT_FALSE(plausible_time(0, 2'000'000'001, 2.0));
}

}  // namespace
}  // namespace earmag::domain
