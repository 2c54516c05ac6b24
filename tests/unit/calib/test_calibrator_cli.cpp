// The calibrator command-line tool as a process: exit codes, JSON output, files written or not.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <argraph/calib/registration.h>
#include <argraph/calib/synthetic.h>

#include "synthetic_points.h"
#include "test_data.h"

namespace argraph::calib {
namespace {

namespace fs = std::filesystem;

struct Run {
  int code = -1;
  std::string out;
};

Run calibrator(const std::string& args) {
  const std::string cmd = std::string(ARGRAPH_BIN_DIR) + "/calibrator " + args + " 2>/dev/null";
  Run r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The string value of "key" in a one-line JSON object ("" when absent).
std::string json_string(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":\"";
  const auto at = json.find(k);
  if (at == std::string::npos) return "";
  const auto end = json.find('"', at + k.size());
  return json.substr(at + k.size(), end - at - k.size());
}

// The first three numbers of the array value of "key".
Eigen::Vector3d json_vec3(const std::string& json, const std::string& key) {
  Eigen::Vector3d v = Eigen::Vector3d::Constant(std::nan(""));
  const auto at = json.find("\"" + key + "\":[");
  if (at != std::string::npos) std::sscanf(json.c_str() + at + key.size() + 4, "%lf,%lf,%lf", &v.x(), &v.y(), &v.z());
  return v;
}

fs::path temp(const std::string& name) { return fs::temp_directory_path() / ("argraph_cli_" + std::to_string(::getpid()) + "_" + name); }

TEST(CalibratorCli, IntrinsicsWritesTheCalibrationAndPrintsJson) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto out = temp("left.yaml");
  auto r = calibrator("intrinsics --images '" + std::string(testing::kOpencvDocData) +
                      "/left[0-9][0-9].jpg' --board chessboard:9x6:0.025 --out " + out.string() + " --json");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("\"ok\":true"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"rejected\":true"), std::string::npos) << "left02 is reported rejected";
  EXPECT_TRUE(fs::exists(out));
  auto back = scene::read_camera_model(out.string());
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_NEAR(back->fx(), 536.07, 0.01 * 536.07);
  fs::remove(out);
}

TEST(CalibratorCli, WritesRosAndOpenCvFormatsToo) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  for (const char* format : {"ros", "opencv"}) {
    const auto out = temp(std::string(format) + ".yaml");
    auto r = calibrator("intrinsics --images '" + std::string(testing::kOpencvDocData) +
                        "/left0[1-9].jpg' --board chessboard:9x6:0.025 --format " + format + " --out " + out.string());
    EXPECT_EQ(r.code, 0) << format;
    auto back = scene::read_camera_model(out.string());
    ASSERT_TRUE(back) << format << ": " << back.error().message;
    EXPECT_GT(back->fx(), 500.0);
    fs::remove(out);
  }
  EXPECT_EQ(calibrator("intrinsics --images '" + std::string(testing::kOpencvDocData) +
                       "/left0[1-9].jpg' --board chessboard:9x6:0.025 --format xml --out /tmp/x.yaml")
                .code,
            2);
}

TEST(CalibratorCli, MissedQualityThresholdWritesNothingAndExitsOne) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto out = temp("strict.yaml");
  auto r = calibrator("intrinsics --images '" + std::string(testing::kOpencvDocData) +
                      "/left0[1-7].jpg' --board chessboard:9x6:0.025 --max-rms-px 0.01 --out " + out.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_FALSE(fs::exists(out));
}

TEST(CalibratorCli, StereoReportsTheMismatchedPairItRejects) {
  // Links to the opencv-doc pairs, with right05 swapped for right09 under its name.
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto dir = temp("pairs");
  fs::create_directories(dir);
  for (int i : {1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14}) {
    char l[32], r[32], src[32];
    std::snprintf(l, sizeof l, "left%02d.jpg", i);
    std::snprintf(r, sizeof r, "right%02d.jpg", i);
    std::snprintf(src, sizeof src, "right%02d.jpg", i == 5 ? 9 : i);
    fs::create_symlink(fs::path(testing::kOpencvDocData) / l, dir / l);
    fs::create_symlink(fs::path(testing::kOpencvDocData) / src, dir / r);
  }
  const auto out = dir / "stereo.yaml";
  auto r = calibrator("stereo --left '" + (dir / "left*.jpg").string() + "' --right '" +
                      (dir / "right*.jpg").string() + "' --board chessboard:9x6:0.025 --out " +
                      out.string() + " --json");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("\"ok\":true"), std::string::npos) << r.out;
  const auto at = r.out.find("right05.jpg\"");
  ASSERT_NE(at, std::string::npos) << r.out;
  const std::string entry = r.out.substr(at, r.out.find('}', at) - at);
  EXPECT_NE(entry.find("\"rejected\":true"), std::string::npos) << entry;
  EXPECT_NE(entry.find("pair RMS"), std::string::npos) << entry;
  EXPECT_TRUE(fs::exists(out));
  fs::remove_all(dir);
}

TEST(CalibratorCli, BadInputExitsTwo) {
  EXPECT_EQ(calibrator("intrinsics --images '/nonexistent/*.png' --board chessboard:9x6:0.025 --out /tmp/x.yaml").code, 2);
  EXPECT_EQ(calibrator("intrinsics --images '/tmp/*.png' --board squares:9 --out /tmp/x.yaml").code, 2);
  EXPECT_EQ(calibrator("intrinsics --board chessboard:9x6:0.025").code, 2);  // missing --images
  EXPECT_EQ(calibrator("").code, 2);                                         // no subcommand
  EXPECT_EQ(calibrator("pivot --poses /nonexistent/poses.txt").code, 2);
}

TEST(CalibratorCli, RegisterPrintsThePoseAndResiduals) {
  const auto cam = testing::distorted_camera();
  const scene::Pose truth = testing::make_pose(0.2, -0.1, 0.3, 0.02, 0.01, 1.0);
  const auto s = testing::make_landmarks(12, truth, cam, 0.0, 0.0, 11);
  const auto cam_file = temp("cam.yaml"), model = temp("model.txt"), pixels = temp("pixels.txt");
  ASSERT_TRUE(scene::write_camera_model(cam_file.string(), cam));
  {
    std::ofstream m(model), p(pixels);
    m.precision(17);
    p.precision(17);
    m << "# x y z\n";
    for (size_t i = 0; i < s.pixels_px.size(); ++i) {
      m << s.points_object_m[i].x() << " " << s.points_object_m[i].y() << " " << s.points_object_m[i].z() << "\n";
      p << s.pixels_px[i].x() << ", " << s.pixels_px[i].y() << "\n";
    }
  }
  auto r = calibrator("register --calibration " + cam_file.string() + " --model-points " + model.string() +
                      " --image-points " + pixels.string() + " --json");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("\"inliers\":12"), std::string::npos) << r.out;
  auto T = scene::parse_pose(json_string(r.out, "T_camera_object"));
  ASSERT_TRUE(T) << r.out;
  EXPECT_LT(rotation_error_deg(*T, truth), 1e-4);
  EXPECT_LT(translation_error_m(*T, truth), 1e-6);
  // Three points are too few.
  {
    std::ofstream m(model), p(pixels);
    for (int i = 0; i < 3; ++i) m << i << " 0 " << i * i << "\n", p << i << " " << i << "\n";
  }
  auto few = calibrator("register --calibration " + cam_file.string() + " --model-points " + model.string() +
                        " --image-points " + pixels.string() + " --json");
  EXPECT_EQ(few.code, 2);
  EXPECT_NE(few.out.find("too_few_points"), std::string::npos) << few.out;
  fs::remove(cam_file);
  fs::remove(model);
  fs::remove(pixels);
}

TEST(CalibratorCli, PivotAndPointerRegister) {
  const Eigen::Vector3d tip(0.0, 0.01, 0.12), pivot(0.2, 0.1, 0.0);
  const auto poses = temp("poses.txt");
  {
    std::ofstream f(poses);
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> a(-0.6, 0.6);
    for (int i = 0; i < 12; ++i) {
      scene::Pose T = testing::make_pose(a(rng), a(rng), a(rng), 0, 0, 0);
      T.translation() = pivot - T.linear() * tip;
      f << scene::format_pose(T) << "\n";
    }
  }
  auto r = calibrator("pivot --poses " + poses.string() + " --json");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_LT((json_vec3(r.out, "p_pointer_tip_m") - tip).norm(), 1e-6) << r.out;
  EXPECT_LT((json_vec3(r.out, "p_world_pivot_m") - pivot).norm(), 1e-6) << r.out;
  fs::remove(poses);

  const auto model = temp("landmarks.txt"), touched = temp("touched.txt");
  const scene::Pose T = testing::make_pose(0.1, 0.2, 0.3, 0.5, 0.0, 0.1);
  {
    std::ofstream m(model), t(touched);
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0, 0.1, 0),
                                    Eigen::Vector3d(0, 0, 0.1)}) {
      const Eigen::Vector3d w = T * p;
      m << p.x() << "," << p.y() << "," << p.z() << "\n";
      t << w.x() << "," << w.y() << "," << w.z() << "\n";
    }
  }
  auto pr = calibrator("pointer-register --model-points " + model.string() + " --touched-points " + touched.string() + " --json");
  EXPECT_EQ(pr.code, 0) << pr.out;
  auto Tw = scene::parse_pose(json_string(pr.out, "T_world_object"));
  ASSERT_TRUE(Tw) << pr.out;
  EXPECT_LT(translation_error_m(*Tw, T), 1e-6);
  {
    std::ofstream m(model);
    m << "0 0 0\n0.1 0 0\n0.2 0 0\n0.3 0 0\n";  // collinear
  }
  auto bad = calibrator("pointer-register --model-points " + model.string() + " --touched-points " + touched.string() + " --json");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.out.find("degenerate"), std::string::npos) << bad.out;
  fs::remove(model);
  fs::remove(touched);
}

}  // namespace
}  // namespace argraph::calib
