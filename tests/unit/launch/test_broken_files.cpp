// The suite of broken launch files in data/broken/: each file states the diagnostics it must
// produce in "# expect: $FILE:LINE:COL: message" comments at its end ($FILE = the file,
// $DIR = its folder), in order; a file that must stay byte-empty has them, one per line, in
// a side file FILE.expect. The test checks that exactly those are reported.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "fake_nodes.h"

namespace argraph::launch::testing {
namespace {
namespace fs = std::filesystem;

const std::string kDir = std::string(ARGRAPH_SOURCE_DIR) + "/tests/unit/launch/data/broken";

struct BrokenCase {
  std::string stem;
  std::string path;
  std::vector<std::string> expected;
};

void PrintTo(const BrokenCase& c, std::ostream* os) { *os << c.stem; }

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size()) {
    s.replace(p, from.size(), to);
  }
  return s;
}

std::vector<BrokenCase> broken_cases() {
  std::vector<BrokenCase> cases;
  for (const auto& e : fs::directory_iterator(kDir)) {
    if (e.path().extension() != ".yaml") continue;
    BrokenCase c{e.path().stem().string(), e.path().string(), {}};
    std::ifstream in(c.path);
    std::string line;
    const std::string tag = "# expect: ";
    auto add = [&](const std::string& text) {
      c.expected.push_back(replace_all(replace_all(text, "$FILE", c.path), "$DIR", kDir));
    };
    while (std::getline(in, line)) {
      if (line.rfind(tag, 0) == 0) add(line.substr(tag.size()));
    }
    std::ifstream side(c.path + ".expect");
    while (std::getline(side, line)) {
      if (!line.empty()) add(line);
    }
    cases.push_back(std::move(c));
  }
  std::sort(cases.begin(), cases.end(),
            [](const BrokenCase& a, const BrokenCase& b) { return a.stem < b.stem; });
  return cases;
}

std::string camel(const std::string& stem) {
  std::string out;
  bool up = true;
  for (char c : stem) {
    if (c == '_') {
      up = true;
      continue;
    }
    out += up ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
    up = false;
  }
  return out;
}

class BrokenLaunchFile : public ::testing::TestWithParam<BrokenCase> {};

TEST_P(BrokenLaunchFile, ReportsExactlyTheExpectedFileLineMessages) {
  const BrokenCase& c = GetParam();
  ASSERT_FALSE(c.expected.empty()) << c.path << " states no '# expect:' line";
  FakeNodes fakes;
  std::vector<Diagnostic> diags;
  auto graph = load_launch_file(c.path, {}, fakes.options(), &diags);
  ASSERT_FALSE(graph.has_value()) << c.path << " loaded without errors";
  EXPECT_EQ(graph.error().code, Error::kInvalidFile);
  std::vector<std::string> got;
  for (const auto& d : diags) got.push_back(d.to_string());
  EXPECT_EQ(got, c.expected);
  // The error message carries the same diagnostics, one per line.
  std::string joined;
  for (const auto& s : got) joined += (joined.empty() ? "" : "\n") + s;
  EXPECT_EQ(graph.error().message, joined);
}

INSTANTIATE_TEST_SUITE_P(Suite, BrokenLaunchFile, ::testing::ValuesIn(broken_cases()),
                         [](const ::testing::TestParamInfo<BrokenCase>& info) {
                           return camel(info.param.stem);
                         });

TEST(BrokenLaunchFileSuite, HasAtLeastFifteenFiles) { EXPECT_GE(broken_cases().size(), 15u); }

}  // namespace
}  // namespace argraph::launch::testing
