// stereo_depth --self-calibrate --marker, run as a process on rendered images with ground
// truth: the synthetic room (libs/camera synthetic.h; rendered by libs/render on EGL, Mesa's
// llvmpipe on CPU machines, as every GL test here) seen from several frames of the rig's
// arc, written as PNG with the rig's intrinsics (its pose wiped). The room's ArUco markers
// (DICT_6X6_250 ids 0, 1, 2; 0.18 m) give the scale; the written baseline is compared with
// the rig's true one, and a marker missing from one image of a pair skips that pair. Real
// photos too, when ARGRAPH_DATA_DIR is set: two views of OpenCV's ChArUco tutorial board
// taken as a "pair", against the camera motion from the board's pose in each.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/camera/source.h>
#include <argraph/camera/synthetic.h>
#include <argraph/scene/camera_model.h>

#include "../../support/pose_angles.h"
#include "../../support/run_binary.h"

namespace argraph::stereo {
namespace {

using test_support::direction_diff_deg;
using test_support::rotation_diff_deg;

// Frames of the rig's 120-frame arc: spread over it (the rig turns and moves, the markers
// stay in view of both cameras).
constexpr int kFrames[] = {0, 20, 40, 60, 80, 100};
constexpr const char* kMarkers =
    " --marker DICT_6X6_250:0:0.18 --marker DICT_6X6_250:1:0.18 --marker DICT_6X6_250:2:0.18";

// Marker `id` of the synthetic room in the right image of `frame`, 1.5 times its size
// around its centre (the white border and the code inside): pixel corners; empty when it is
// not in front of the right camera.
std::vector<cv::Point> right_image_quad(const camera::SyntheticRoom& room, int frame, int id) {
  const scene::Pose T_right_world = room.T_world_right(frame).inverse();
  std::vector<cv::Point> quad;
  for (const auto& m : room.markers) {
    if (m.id != id) continue;
    for (const auto& c : m.corners_m()) {
      const Eigen::Vector3d w(m.center_m[0] + 1.5 * (c[0] - m.center_m[0]),
                              m.center_m[1] + 1.5 * (c[1] - m.center_m[1]), c[2]);
      const Eigen::Vector3d p = T_right_world * w;
      if (p.z() <= 0) return {};
      quad.emplace_back(int(room.right.fx() * p.x() / p.z() + room.right.cx()),
                        int(room.right.fy() * p.y() / p.z() + room.right.cy()));
    }
  }
  return quad;
}

// The JSON line's integer field `key` (-1 when absent).
int json_int(const std::string& json, const std::string& key) {
  const auto p = json.find("\"" + key + "\":");
  return p == std::string::npos ? -1 : std::atoi(json.c_str() + p + key.size() + 3);
}

class StereoDepthMarkerCli : public ::testing::Test {
 protected:
  // Renders the pairs and writes them, with the intrinsics, once for the suite.
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/stereo_depth_marker_" +
                           std::to_string(::getpid()));
    ASSERT_EQ(std::system(("mkdir -p '" + *dir_ + "'").c_str()), 0);
    auto src = camera::open_source("synthetic:room");
    ASSERT_TRUE(src) << src.error().message;
    const int last = *std::max_element(std::begin(kFrames), std::end(kFrames));
    for (int f = 0; f <= last; ++f) {
      const bool keep = std::find(std::begin(kFrames), std::end(kFrames), f) != std::end(kFrames);
      auto r =
          (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const camera::FrameView> v) {
            if (!keep) return;
            for (int s = 0; s < 2; ++s) {
              const cv::Mat img(v[s].height_px, v[s].width_px, CV_8UC3,
                                const_cast<std::uint8_t*>(v[s].data), v[s].step_bytes);
              ASSERT_TRUE(cv::imwrite(image(s, f), img));
            }
          });
      ASSERT_TRUE(r) << r.error().message;
    }
    // The rig's intrinsics (pinhole, no distortion), with its pose and projections wiped.
    const auto cams = (*src)->cameras();
    ASSERT_EQ(cams.size(), 2u);
    scene::StereoModel intr;
    intr.left = cams[0];
    intr.right = cams[1];
    for (scene::CameraModel* c : {&intr.left, &intr.right}) {
      c->R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      c->P = {};
    }
    intr.R_right_left = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    intr.t_right_left_m = {0, 0, 0};
    ASSERT_TRUE(scene::write_stereo_model(*dir_ + "/intrinsics.yaml", intr));
  }
  static void TearDownTestSuite() {
    if (dir_) (void)std::system(("rm -rf '" + *dir_ + "'").c_str());
    delete dir_;
    dir_ = nullptr;
  }
  static std::string image(int side, int frame) {
    return *dir_ + (side == 0 ? "/left" : "/right") + std::to_string(frame) + ".png";
  }
  // The right image of `frame` and the outline of marker `id` in it (right_image_quad), for
  // the tests that edit that marker there.
  static void right_image_and_quad(int frame, int id, cv::Mat* right,
                                   std::vector<cv::Point>* quad) {
    *right = cv::imread(image(1, frame));
    ASSERT_FALSE(right->empty()) << image(1, frame);
    *quad = right_image_quad(camera::SyntheticRoom::make_default(), frame, id);
    ASSERT_EQ(quad->size(), 4u);
  }
  void SetUp() override { ASSERT_NE(dir_, nullptr); }
  std::string path(const std::string& name) const {
    return *dir_ + "/" + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
           name;
  }

  // Runs stereo_depth with `args`; returns its exit code, stdout in out_, stderr in err_.
  int run(const std::string& args) {
    return test_support::run_binary("stereo_depth", args, path(""), &out_, &err_);
  }
  // --self-calibrate over the pairs, right image of `frame` replaced by `right_of_frame`.
  static std::string selfcal(int frame = -1, const std::string& right_of_frame = "") {
    std::string s = "--self-calibrate --intrinsics '" + *dir_ + "/intrinsics.yaml'";
    for (int f : kFrames)
      s += " --left '" + image(0, f) + "' --right '" + (f == frame ? right_of_frame : image(1, f)) +
           "'";
    return s;
  }

  // The rig's true pose: X_right = R * X_left + t.
  static cv::Vec3d true_t_right_left_m() {
    const auto room = camera::SyntheticRoom::make_default();
    const scene::Pose T_right_left = room.T_world_right(0).inverse() * room.T_world_left(0);
    const Eigen::Vector3d t = T_right_left.translation();
    return {t.x(), t.y(), t.z()};
  }

  static std::string* dir_;
  std::string out_, err_;
};
std::string* StereoDepthMarkerCli::dir_ = nullptr;

TEST_F(StereoDepthMarkerCli, TheRoomsMarkersGiveTheRigsTrueBaseline) {
  ASSERT_EQ(run(selfcal() + kMarkers + " --marker-refinement apriltag --calibration-out '" +
                path("rig.yaml") + "' --json"),
            0)
      << err_ << out_;
  std::printf("%s", out_.c_str());
  EXPECT_NE(out_.find("\"scale_from\":\"marker\""), std::string::npos) << out_;
  // Each marker in each pair is one view: at least two markers in every pair.
  EXPECT_GE(json_int(out_, "marker_views"), 2 * int(std::size(kFrames))) << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  const cv::Vec3d t_true = true_t_right_left_m();
  const double dir_deg = direction_diff_deg(cv::Vec3d(rig->t_right_left_m.data()), t_true);
  std::printf("baseline %.5f m vs true %.5f m (%+.2f%%), direction %.3f deg\n", rig->baseline_m(),
              cv::norm(t_true), 100 * (rig->baseline_m() / cv::norm(t_true) - 1), dir_deg);
  // Measured +2.7% (direction 0.42 deg): mostly the self-calibrated pose's 0.11 deg turn
  // about y, ~1 px of the markers' ~35 px disparity (stereo_scale_synthetic_test: with the
  // true pose the same detections give the baseline within 1%).
  EXPECT_NEAR(rig->baseline_m() / cv::norm(t_true), 1.0, 0.04);
  EXPECT_LT(dir_deg, 2.0);
}

// --refine-rig-pose: the markers also refine the self-calibrated rotation and direction, so
// that pose's error leaves the baseline.
TEST_F(StereoDepthMarkerCli, RefiningTheRigPoseOnTheMarkersTakesItsErrorOutOfTheBaseline) {
  ASSERT_EQ(run(selfcal() + kMarkers + " --marker-refinement apriltag --refine-rig-pose " +
                "--calibration-out '" + path("rig.yaml") + "' --json"),
            0)
      << err_ << out_;
  std::printf("%s", out_.c_str());
  EXPECT_NE(out_.find("\"rig_pose_refined\":true"), std::string::npos) << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  const cv::Vec3d t_true = true_t_right_left_m();
  const double dir_deg = direction_diff_deg(cv::Vec3d(rig->t_right_left_m.data()), t_true);
  // The true rotation is the identity.
  const double rot_deg =
      rotation_diff_deg(cv::Matx33d(rig->R_right_left.data()), cv::Matx33d::eye());
  std::printf(
      "refined: baseline %.5f m vs true %.5f m (%+.2f%%), direction %.3f deg, rotation "
      "%.3f deg\n",
      rig->baseline_m(), cv::norm(t_true), 100 * (rig->baseline_m() / cv::norm(t_true) - 1),
      dir_deg, rot_deg);
  // Measured +0.42%, direction 0.06 deg, rotation 0.022 deg (without: +2.7%, 0.42, 0.11).
  EXPECT_NEAR(rig->baseline_m() / cv::norm(t_true), 1.0, 0.01);
  EXPECT_LT(dir_deg, 0.3);
  EXPECT_LT(rot_deg, 0.06);
}

TEST_F(StereoDepthMarkerCli, AMarkerInOneImageOnlySkipsThatPairForItWithAWarning) {
  // Marker 1 painted over in the right image of frame 40 (its true corners, projected).
  const int frame = 40;
  cv::Mat right;
  std::vector<cv::Point> quad;
  ASSERT_NO_FATAL_FAILURE(right_image_and_quad(frame, 1, &right, &quad));
  cv::fillConvexPoly(right, quad, cv::Scalar(128, 128, 128));
  const std::string painted = path("right_painted.png");
  ASSERT_TRUE(cv::imwrite(painted, right));

  ASSERT_EQ(
      run(selfcal(frame, painted) + kMarkers + " --marker-refinement apriltag --calibration-out '" +
          path("rig.yaml") + "' --json"),
      0)
      << err_;
  EXPECT_NE(err_.find("marker DICT_6X6_250:1 found in '" + image(0, frame) + "' but not in '" +
                      painted + "'; pair 3 skipped for it"),
            std::string::npos)
      << err_;
  // The same run without the painting has one view more.
  const int views = json_int(out_, "marker_views");
  ASSERT_EQ(run(selfcal() + kMarkers + " --marker-refinement apriltag --calibration-out '" +
                path("rig2.yaml") + "' --json"),
            0)
      << err_;
  EXPECT_EQ(views + 1, json_int(out_, "marker_views")) << out_;
}

// Marker 1 moved down by 12 rows in the right image of frame 40: off the epipolar lines, it
// does not fit the self-calibrated pose (reprojection above 2 px), so that view is left out
// with a warning and the others give the scale as before.
TEST_F(StereoDepthMarkerCli, AViewThatDoesNotFitThePoseIsLeftOutWithAWarning) {
  const int frame = 40;
  cv::Mat right;
  std::vector<cv::Point> quad;
  ASSERT_NO_FATAL_FAILURE(right_image_and_quad(frame, 1, &right, &quad));
  const cv::Rect box = cv::boundingRect(quad);
  const cv::Mat patch = right(box).clone();
  right(box).setTo(cv::Scalar(128, 128, 128));
  patch.copyTo(right(box + cv::Point(0, 12)));
  const std::string moved = path("right_moved.png");
  ASSERT_TRUE(cv::imwrite(moved, right));

  ASSERT_EQ(
      run(selfcal(frame, moved) + kMarkers + " --marker-refinement apriltag --calibration-out '" +
          path("rig.yaml") + "' --json"),
      0)
      << err_;
  EXPECT_NE(err_.find("warning: " + image(0, frame) + " marker DICT_6X6_250:1 left out"),
            std::string::npos)
      << err_;
  EXPECT_NE(err_.find("poor fit"), std::string::npos) << err_;
  const int views = json_int(out_, "marker_views");
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  EXPECT_NEAR(rig->baseline_m() / camera::SyntheticRoom::make_default().baseline_m, 1.0, 0.04);
  ASSERT_EQ(run(selfcal() + kMarkers + " --marker-refinement apriltag --calibration-out '" +
                path("rig2.yaml") + "' --json"),
            0)
      << err_;
  EXPECT_EQ(views + 1, json_int(out_, "marker_views")) << out_;
}

TEST_F(StereoDepthMarkerCli, AMarkerNotInAnyPairIsAnInputErrorAndNothingIsWritten) {
  EXPECT_EQ(run(selfcal() + " --marker DICT_6X6_250:42:0.18 --calibration-out '" +
                path("rig.yaml") + "' --json"),
            1);
  EXPECT_NE(err_.find("marker(s) DICT_6X6_250:42 not found in both images of any of the 6 "
                      "pair(s)"),
            std::string::npos)
      << err_;
  EXPECT_NE(out_.find("\"status\":\"error\""), std::string::npos) << out_;
  EXPECT_FALSE(std::ifstream(path("rig.yaml")).good()) << "nothing is written on failure";
}

// Real photos (ARGRAPH_DATA_DIR/opencv-aruco, OpenCV's aruco calibration tutorial): one
// camera seen the ChArUco board (5x7 squares of 0.04 m, its 17 markers 0.02 m, DICT_6X6_250)
// from four places; two of its images make a "stereo pair" whose rig is the camera's motion
// between them. Reference: that motion from the board's pose in each image (ChArUco corners,
// cv::aruco::estimatePoseCharucoBoard with the tutorial's calibration of these images).
class ArucoPhotos : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* d = std::getenv("ARGRAPH_DATA_DIR");
    if (!d || !*d) GTEST_SKIP() << "ARGRAPH_DATA_DIR is not set";
    data_ = std::string(d) + "/opencv-aruco";
    if (!cv::haveImageReader(data_ + "/img_00.jpg")) GTEST_SKIP() << data_ << "/img_00.jpg missing";
    cv::FileStorage fs(data_ + "/tutorial_camera_charuco.yml", cv::FileStorage::READ);
    ASSERT_TRUE(fs.isOpened());
    fs["camera_matrix"] >> K_;
    fs["distortion_coefficients"] >> D_;
    ASSERT_EQ(K_.size(), cv::Size(3, 3));
    dir_ = ::testing::TempDir() + "/stereo_depth_aruco_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    ASSERT_EQ(std::system(("mkdir -p '" + dir_ + "'").c_str()), 0);
    scene::StereoModel intr;
    std::vector<double> dist(D_.begin<double>(), D_.end<double>());
    intr.left = scene::CameraModel::pinhole(640, 480, K_.at<double>(0, 0), K_.at<double>(1, 1),
                                            K_.at<double>(0, 2), K_.at<double>(1, 2));
    intr.left.D = dist;
    intr.right = intr.left;
    intr.R_right_left = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    intr.t_right_left_m = {0, 0, 0};
    ASSERT_TRUE(scene::write_stereo_model(dir_ + "/intrinsics.yaml", intr));
  }
  void TearDown() override {
    if (!dir_.empty()) (void)std::system(("rm -rf '" + dir_ + "'").c_str());
  }
  std::string image(int i) const { return data_ + "/img_0" + std::to_string(i) + ".jpg"; }

  // T_camera_board of image i (4x4), from its ChArUco corners.
  cv::Matx44d board_pose(int i) const {
    const cv::Mat img = cv::imread(image(i));
    auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
    auto board = cv::aruco::CharucoBoard::create(5, 7, 0.04f, 0.02f, dict);
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids);
    std::vector<cv::Point2f> cc;
    std::vector<int> cids;
    cv::aruco::interpolateCornersCharuco(corners, ids, img, board, cc, cids, K_, D_);
    cv::Vec3d rvec, tvec;
    EXPECT_GE(cids.size(), 20u) << image(i);
    EXPECT_TRUE(cv::aruco::estimatePoseCharucoBoard(cc, cids, board, K_, D_, rvec, tvec))
        << image(i);
    cv::Matx33d R;
    cv::Rodrigues(rvec, R);
    cv::Matx44d T = cv::Matx44d::eye();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T(r, c) = R(r, c);
      T(r, 3) = tvec[r];
    }
    return T;
  }

  // Runs stereo_depth with `args`; returns its exit code, stdout in out_, stderr in err_.
  int run(const std::string& args) {
    return test_support::run_binary("stereo_depth", args, dir_ + "/", &out_, &err_);
  }

  std::string data_, dir_, out_, err_;
  cv::Mat K_, D_;
};

TEST_F(ArucoPhotos, TheBoardsMarkersGiveTheCameraMotionBetweenTwoPhotos) {
  std::string markers;
  for (int id = 0; id < 17; ++id)
    markers += " --marker DICT_6X6_250:" + std::to_string(id) + ":0.02";
  for (const auto& [l, r] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{2, 3}, std::pair{1, 3}}) {
    // X_r = T_r_board T_l_board^-1 X_l.
    const cv::Matx44d T = board_pose(r) * board_pose(l).inv();
    const cv::Vec3d t_ref(T(0, 3), T(1, 3), T(2, 3));
    for (const char* extra : {"", " --refine-rig-pose"}) {
      ASSERT_EQ(run("--self-calibrate --left '" + image(l) + "' --right '" + image(r) +
                    "' --intrinsics '" + dir_ + "/intrinsics.yaml'" + markers +
                    " --marker-refinement apriltag --calibration-out '" + dir_ +
                    "/rig.yaml' --json" + extra),
                0)
          << l << "-" << r << extra << ": " << err_;
      auto rig = scene::read_stereo_model(dir_ + "/rig.yaml");
      ASSERT_TRUE(rig) << rig.error().message;
      // Two views of a moving camera, not always a left/right rig: a motion the
      // left-reference rectification cannot take (the second camera not to the right) is
      // written without a rectification, with a warning, not refused.
      const bool rectified = out_.find("\"rectified\":true") != std::string::npos;
      EXPECT_TRUE(rectified || out_.find("\"rectified\":false") != std::string::npos) << out_;
      EXPECT_EQ(!rectified, err_.find("carries no rectification") != std::string::npos) << err_;
      if (!rectified) {
        EXPECT_EQ(rig->right.P, (std::array<double, 12>{}));
      }
      const double dir_deg = direction_diff_deg(cv::Vec3d(rig->t_right_left_m.data()), t_ref);
      std::printf(
          "img_0%d -> img_0%d%s: baseline %.5f m vs the board poses' %.5f m (%+.2f%%), "
          "direction %.2f deg, %d marker views\n",
          l, r, extra, rig->baseline_m(), cv::norm(t_ref),
          100 * (rig->baseline_m() / cv::norm(t_ref) - 1), dir_deg, json_int(out_, "marker_views"));
      // Measured (apriltag corners): baseline -2.2 / +0.8 / +3.2 / -2.2%, direction 2.1-3.3
      // deg with the self-calibrated pose; -1.1 / +0.3 / +0.1 / +1.2%, 0.6-1.5 deg with the
      // pose refined on the markers.
      const bool refined = *extra != '\0';
      EXPECT_NEAR(rig->baseline_m() / cv::norm(t_ref), 1.0, refined ? 0.02 : 0.05)
          << l << "-" << r << extra;
      EXPECT_LT(dir_deg, refined ? 2.0 : 4.0) << l << "-" << r << extra;
    }
  }
}

}  // namespace
}  // namespace argraph::stereo
