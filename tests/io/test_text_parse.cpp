// Low-level text helpers of the importers (src/io/text_parse.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "io/text_parse.hpp"

namespace sinsid::io::internal {
namespace {

TEST(TextParse, ParseDoubleAcceptsNumbersAndRejectsJunk) {
  double v = 0;
  EXPECT_EQ(ParseDouble("1.5", &v), NumStatus::kOk);
  EXPECT_EQ(v, 1.5);
  EXPECT_EQ(ParseDouble("  -2.5e-3 ", &v), NumStatus::kOk);
  EXPECT_EQ(v, -2.5e-3);
  EXPECT_EQ(ParseDouble("+7", &v), NumStatus::kOk);
  EXPECT_EQ(v, 7.0);
  EXPECT_EQ(ParseDouble("", &v), NumStatus::kEmpty);
  EXPECT_EQ(ParseDouble("   ", &v), NumStatus::kEmpty);
  EXPECT_EQ(ParseDouble("1.5x", &v), NumStatus::kNotNumber);
  EXPECT_EQ(ParseDouble("abc", &v), NumStatus::kNotNumber);
  EXPECT_EQ(ParseDouble("+-1", &v), NumStatus::kNotNumber);
  EXPECT_EQ(ParseDouble("0x10", &v), NumStatus::kNotNumber);
  EXPECT_EQ(ParseDouble("nan", &v), NumStatus::kNonFinite);
  EXPECT_EQ(ParseDouble("-inf", &v), NumStatus::kNonFinite);
  EXPECT_EQ(ParseDouble("Infinity", &v), NumStatus::kNonFinite);
  EXPECT_EQ(ParseDouble("1e999", &v), NumStatus::kOutOfRange);
}

TEST(TextParse, ParseDoubleIsExactForRoundTripText) {
  // Shortest round-trip text from AppendDouble parses back bit-identically.
  for (double x : {0.1, 1.0 / 3.0, -9.80665, 1e-300, 6.02214076e23, 4.9e-324,
                   std::numeric_limits<double>::max()}) {
    std::string s;
    AppendDouble(&s, x);
    double y = 0;
    ASSERT_EQ(ParseDouble(s, &y), NumStatus::kOk) << s;
    EXPECT_EQ(x, y) << s;
  }
}

TEST(TextParse, SecondsFromNanosecondsAreExact) {
  std::string s;
  AppendSecondsNs(&s, 408639'749000001);
  EXPECT_EQ(s, "408639.749000001");
  s.clear();
  AppendSecondsNs(&s, -1);
  EXPECT_EQ(s, "-0.000000001");
  double v = 0;
  ASSERT_EQ(ParseDouble("408639.749000001", &v), NumStatus::kOk);
  EXPECT_EQ(SToNs(v), 408639'749000001);
}

TEST(TextParse, SplitFieldsCountsAllFields) {
  std::string_view f[3];
  EXPECT_EQ(SplitFields("a, b ,c,d", ',', f, 3), 4u);
  EXPECT_EQ(f[1], "b");
  EXPECT_EQ(SplitFields("  1\t2   3 ", kWhitespace, f, 3), 3u);
  EXPECT_EQ(f[2], "3");
  EXPECT_EQ(SplitFields("", kWhitespace, f, 3), 0u);
  EXPECT_EQ(SplitFields("", ',', f, 3), 1u);  // one empty field
  EXPECT_EQ(SplitFields("1,,3", ',', f, 3), 3u);
  EXPECT_TRUE(f[1].empty());
}

TEST(TextParse, LineCursorHandlesCrlfAndUnterminatedLastLine) {
  LineCursor c("a\r\nb\n\nc");
  std::string_view l;
  ASSERT_TRUE(c.Next(&l));
  EXPECT_EQ(l, "a");
  EXPECT_EQ(c.line_no(), 1);
  ASSERT_TRUE(c.Next(&l));
  EXPECT_EQ(l, "b");
  ASSERT_TRUE(c.Next(&l));
  EXPECT_TRUE(l.empty());
  ASSERT_TRUE(c.Next(&l));
  EXPECT_EQ(l, "c");
  EXPECT_EQ(c.line_no(), 4);
  EXPECT_TRUE(c.unterminated());
  EXPECT_FALSE(c.Next(&l));
}

TEST(TextParse, DaysFromCivilMatchesKnownEpochs) {
  EXPECT_EQ(DaysFromCivil(1970, 1, 1), 0);
  EXPECT_EQ(DaysFromCivil(1980, 1, 6) * 86400, kGpsEpochUnix_s);
  EXPECT_EQ(DaysFromCivil(2000, 3, 1), 11017);
  EXPECT_EQ(DaysFromCivil(1969, 12, 31), -1);
}

TEST(TextParse, ColumnCountErrorNamesTheMissingField) {
  const char* names[3] = {"time", "a", "b"};
  const Error e = ColumnCountError("f.txt", 4, 1, 3, names, true);
  EXPECT_EQ(e.field, "a");
  EXPECT_NE(e.ToString().find("f.txt:4"), std::string::npos);
  EXPECT_NE(e.message.find("truncated"), std::string::npos);
  const Error e2 = ColumnCountError("f.txt", 5, 4, 3, names, false);
  EXPECT_NE(e2.message.find("wrong column count"), std::string::npos);
}

}  // namespace
}  // namespace sinsid::io::internal
