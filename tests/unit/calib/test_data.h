#pragma once
// Shared test data: the opencv-doc chessboard images (9x6 inner corners), detected once per
// test binary, and $ARGRAPH_DATA_DIR/opencv-aruco.

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <argraph/calib/board.h>

namespace argraph::calib::testing {

inline const char* kOpencvDocData = "/usr/share/doc/opencv-doc/examples/data";

inline std::vector<std::string> doc_images(const char* side) {
  std::vector<std::string> paths;
  for (int i = 1; i <= 14; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "/%s%02d.jpg", side, i);
    paths.push_back(std::string(kOpencvDocData) + name);
  }
  return paths;
}

inline bool have_doc_images() {
  std::FILE* f = std::fopen((std::string(kOpencvDocData) + "/left01.jpg").c_str(), "rb");
  if (!f) return false;
  std::fclose(f);
  return true;
}

/// Observations of left01..14 or right01..14 (cached).
inline const std::vector<BoardObservation>& doc_views(const char* side) {
  static std::vector<BoardObservation> left, right;
  auto& v = std::string(side) == "left" ? left : right;
  if (v.empty()) {
    BoardSpec b;  // chessboard 9x6, 25 mm (the true square size is not published; scale only)
    v = detect_board_in_files(doc_images(side), b, {}, nullptr);
  }
  return v;
}

inline std::string aruco_dir() {
  const char* d = std::getenv("ARGRAPH_DATA_DIR");
  return d ? std::string(d) + "/opencv-aruco" : std::string();
}

}  // namespace argraph::calib::testing
