#include <gtest/gtest.h>

#include "sinsid/core/hash.hpp"
#include "sinsid/core/status.hpp"

namespace sinsid {

TEST(Status, ErrorNamesFileLineAndField) {
  const Error e = BadInput("imu.csv", 12, "gyro_x", "not a finite number");
  EXPECT_EQ(e.ToString(), "imu.csv:12: field 'gyro_x': not a finite number");
  EXPECT_EQ(e.ExitStatus(), 2);
  EXPECT_EQ(IoError("x", "cannot open").ExitStatus(), 1);
}

TEST(Status, ExpectedHoldsValueOrError) {
  Expected<int> a = 3;
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(*a, 3);
  Expected<int> b = BadInput("f", 1, "c", "m");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().field, "c");
}

TEST(Hash, Sha256KnownVector) {
  // FIPS 180-2 test vector "abc".
  EXPECT_EQ(Sha256Hex(std::string_view("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

}  // namespace sinsid
