// stereo_depth --self-calibrate, run as a process: the opencv-doc chessboard pairs with the
// cameras' intrinsics give a calibration file whose baseline is the chessboard stereo
// calibration's, which --calibration reads back with the rectification the file carries;
// bad usage is refused with a reason.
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
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <argraph/calib/stereo.h>
#include <argraph/convert/convert.h>
#include <argraph/node/node.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>
#include <argraph/stereo/rectifier.h>

#include "../../support/graph_process.h"
#include "../../support/opencv_doc_pairs.h"
#include "../../support/pose_angles.h"
#include "../../support/run_binary.h"

namespace argraph::stereo {
namespace {

using test_support::direction_diff_deg;
using test_support::doc_image;
using test_support::rotation_diff_deg;

// Two CV_32FC1 maps (NaN = unknown) are the same bit for bit: the same pixels unknown and
// the same values elsewhere, and at least a quarter known (a map, not all unknown).
void expect_same_map(const cv::Mat& got, const cv::Mat& want, const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  cv::Mat a = got.clone(), b = want.clone();
  const cv::Mat nan_a = a != a, nan_b = b != b;
  EXPECT_EQ(cv::norm(nan_a, nan_b, cv::NORM_INF), 0) << what << ": other pixels unknown";
  a.setTo(0, nan_a);
  b.setTo(0, nan_b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << what << ": other values";
  EXPECT_GT(cv::countNonZero(~nan_a), int(a.total() / 4)) << what << ": mostly unknown";
}

class StereoDepthSelfCalCli : public ::testing::Test {
 protected:
  // The reference (each camera's intrinsics, then cv::stereoCalibrate) once for the suite.
  static void SetUpTestSuite() {
    if (!cv::haveImageReader(doc_image("left", 1))) return;
    pairs_ = new std::vector<std::pair<std::string, std::string>>();
    const auto doc = test_support::doc_pairs();
    for (std::size_t i = 0; i < doc.left.size(); ++i)
      pairs_->emplace_back(doc.left[i], doc.right[i]);
    auto obs = calib::detect_stereo_pairs(doc.left, doc.right, calib::BoardSpec{}, {}, nullptr);
    ASSERT_TRUE(obs) << obs.error().message;
    auto ref = calib::calibrate_stereo(obs->first, obs->second);
    ASSERT_TRUE(ref) << ref.error().message;
    ref_ = new scene::StereoModel(ref->model);
  }
  static void TearDownTestSuite() {
    delete ref_;
    delete pairs_;
    ref_ = nullptr;
    pairs_ = nullptr;
  }

  void SetUp() override {
    if (!cv::haveImageReader(doc_image("left", 1)))
      GTEST_SKIP() << "opencv-doc images not installed";
    ASSERT_NE(ref_, nullptr);
    dir_ = ::testing::TempDir() + "/stereo_depth_selfcal_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    ASSERT_EQ(std::system(("mkdir -p '" + dir_ + "'").c_str()), 0);
    // The intrinsics file: the reference's K and D, with its pose and rectification wiped
    // (the self-calibration must not read them).
    scene::StereoModel intr = *ref_;
    intr.R_right_left = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    intr.t_right_left_m = {0, 0, 0};
    for (scene::CameraModel* c : {&intr.left, &intr.right}) {
      c->R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      c->P = {};
    }
    ASSERT_TRUE(scene::write_stereo_model(path("intrinsics.yaml"), intr));
  }
  void TearDown() override {
    if (!dir_.empty()) (void)std::system(("rm -rf '" + dir_ + "'").c_str());
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }

  // Runs stereo_depth with `args`; returns its exit code, stdout in out_, stderr in err_.
  int run(const std::string& args) {
    return test_support::run_binary("stereo_depth", args, path(""), &out_, &err_);
  }
  // --left/--right for the first n pairs (all for n < 0).
  static std::string pair_args(int n = -1) {
    std::string s;
    for (int i = 0; i < int(pairs_->size()) && (n < 0 || i < n); ++i)
      s += " --left '" + (*pairs_)[i].first + "' --right '" + (*pairs_)[i].second + "'";
    return s;
  }
  std::string selfcal(int n = -1) const {
    return "--self-calibrate" + pair_args(n) + " --intrinsics '" + path("intrinsics.yaml") + "'";
  }

  static scene::StereoModel* ref_;
  static std::vector<std::pair<std::string, std::string>>* pairs_;
  std::string dir_, out_, err_;
};
scene::StereoModel* StereoDepthSelfCalCli::ref_ = nullptr;
std::vector<std::pair<std::string, std::string>>* StereoDepthSelfCalCli::pairs_ = nullptr;

TEST_F(StereoDepthSelfCalCli, ChessboardScaleWritesTheStereoCalibrationBaselineAndReadsBack) {
  ASSERT_EQ(run(selfcal() + " --chessboard 9x6:0.025 --calibration-out '" + path("rig.yaml") +
                "' --json"),
            0)
      << err_;
  std::printf("%s", out_.c_str());
  EXPECT_NE(out_.find("\"status\":\"ok\""), std::string::npos) << out_;
  EXPECT_NE(out_.find("\"scale_from\":\"chessboard\""), std::string::npos) << out_;
  EXPECT_NE(out_.find("\"board_views\":" + std::to_string(pairs_->size())), std::string::npos)
      << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  // The unit test of the scale measured 1.6% on these pairs (the self-calibrated pose's
  // error, not the scale's: 0.005% with the calibrated pose).
  EXPECT_NEAR(rig->baseline_m() / ref_->baseline_m(), 1.0, 0.03);
  const double dir_deg = direction_diff_deg(rig->t_right_left_m, ref_->t_right_left_m);
  std::printf("baseline %.5f m vs stereoCalibrate %.5f m, direction %.3f deg, rotation %.3f deg\n",
              rig->baseline_m(), ref_->baseline_m(), dir_deg,
              rotation_diff_deg(rig->R_right_left, ref_->R_right_left));
  EXPECT_LT(dir_deg, 2.0);
  EXPECT_LT(rotation_diff_deg(rig->R_right_left, ref_->R_right_left), 1.0);
  EXPECT_EQ(rig->left.K, ref_->left.K);
  EXPECT_EQ(rig->right.D, ref_->right.D);

  // Read back by the disparity mode.
  const int rc = run("--left '" + (*pairs_)[0].first + "' --right '" + (*pairs_)[0].second +
                     "' --calibration '" + path("rig.yaml") + "' --disparity-out '" +
                     path("d.pfm") + "' --json");
  ASSERT_TRUE(rc == 0 || rc == 3) << rc << " " << err_;
  auto d = scene::read_pfm(path("d.pfm"));
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->size(), cv::Size(640, 480));
}

// --refine-rig-pose: the boards also refine the self-calibrated pose (a stereo calibration
// with the intrinsics fixed), so its error leaves the baseline.
TEST_F(StereoDepthSelfCalCli, RefiningTheRigPoseOnTheBoardsGivesTheStereoCalibrationsPose) {
  ASSERT_EQ(run(selfcal() + " --chessboard 9x6:0.025 --refine-rig-pose --calibration-out '" +
                path("rig.yaml") + "' --json"),
            0)
      << err_;
  std::printf("%s", out_.c_str());
  EXPECT_NE(out_.find("\"rig_pose_refined\":true"), std::string::npos) << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  const double dir_deg = direction_diff_deg(rig->t_right_left_m, ref_->t_right_left_m);
  const double rot_deg = rotation_diff_deg(rig->R_right_left, ref_->R_right_left);
  std::printf(
      "refined: baseline %.5f m vs stereoCalibrate %.5f m (%+.2f%%), direction %.3f deg, "
      "rotation %.3f deg\n",
      rig->baseline_m(), ref_->baseline_m(), 100 * (rig->baseline_m() / ref_->baseline_m() - 1),
      dir_deg, rot_deg);
  EXPECT_NEAR(rig->baseline_m() / ref_->baseline_m(), 1.0, 0.005);
  EXPECT_LT(dir_deg, 0.2);
  EXPECT_LT(rot_deg, 0.1);
}

// --dense-iterations: the dense refinement (DenseRefineOptions) after the sparse pose, its
// matcher over the pipeline's disparities; the pose stays within issue 10's bounds of the
// chessboard stereo calibration on these pairs (whose texture beside the board is thin:
// the library leaves the stage off by default for such scenes).
TEST_F(StereoDepthSelfCalCli, DenseIterationsRefineThePoseWithinTheIssuesBounds) {
  ASSERT_EQ(run(selfcal() + " --baseline 0.0835 --dense-iterations 2 --calibration-out '" +
                path("rig.yaml") + "' --json"),
            0)
      << err_;
  std::printf("%s", out_.c_str());
  EXPECT_NE(out_.find("\"dense_iterations\":2"), std::string::npos) << out_;
  const auto at = out_.find("\"dense_correspondences\":");
  ASSERT_NE(at, std::string::npos) << out_;
  EXPECT_GT(std::atoi(out_.c_str() + at + 24), 100) << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  const double dir_deg = direction_diff_deg(rig->t_right_left_m, ref_->t_right_left_m);
  const double rot_deg = rotation_diff_deg(rig->R_right_left, ref_->R_right_left);
  std::printf("dense: direction %.3f deg, rotation %.3f deg from stereoCalibrate\n", dir_deg,
              rot_deg);
  EXPECT_LT(dir_deg, 2.0);
  EXPECT_LT(rot_deg, 1.0);
}

TEST_F(StereoDepthSelfCalCli, AKnownBaselineSetsTheLengthAndGoesOnToTheDisparity) {
  const int rc = run(selfcal(4) + " --baseline 0.2 --calibration-out '" + path("rig.yaml") +
                     "' --disparity-out '" + path("d.pfm") + "' --json");
  ASSERT_TRUE(rc == 0 || rc == 3) << rc << " " << err_;
  EXPECT_NE(out_.find("\"scale_from\":\"baseline\""), std::string::npos) << out_;
  EXPECT_NE(out_.find("\"node\":\"stereo_depth\",\"status\""), std::string::npos)
      << "no disparity summary line: " << out_;
  auto rig = scene::read_stereo_model(path("rig.yaml"));
  ASSERT_TRUE(rig) << rig.error().message;
  EXPECT_NEAR(rig->baseline_m(), 0.2, 1e-9);
  auto d = scene::read_pfm(path("d.pfm"));
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->size(), cv::Size(640, 480));
}

// The file carries the self-calibrated pose's rectification (left_reference_rectification,
// disparity 0 at infinity) in its cameras' R and P: --calibration reads it back to the same
// disparities as the self-calibrating run's own, and Rectifier::create (a calibration file)
// and create_from_cameras (/camera/<side>/calibration, which the grabber publishes from the
// file) give the same rectified pair.
TEST_F(StereoDepthSelfCalCli, TheFileCarriesTheRectificationThatBothCalibrationPathsUse) {
  // These pairs' rig has its right camera 1.4 deg forward of the left x axis: keeping the
  // left camera would move points by 2.6 px at 128 px of disparity, over the default 0.25.
  for (const char* keep : {"", " --keep-left 0", " --keep-left 5"}) {
    SCOPED_TRACE(*keep ? keep : "default --keep-left");
    int rc = run(selfcal(4) + keep + " --baseline 0.2 --calibration-out '" + path("rig.yaml") +
                 "' --disparity-out '" + path("self.pfm") + "' --json");
    ASSERT_TRUE(rc == 0 || rc == 3) << rc << " " << err_;
    std::printf("%s", out_.c_str());
    EXPECT_NE(out_.find("\"rectified\":true"), std::string::npos) << out_;
    const bool kept = out_.find("\"left_kept\":true") != std::string::npos;
    ASSERT_TRUE(kept || out_.find("\"left_kept\":false") != std::string::npos) << out_;
    auto rig = scene::read_stereo_model(path("rig.yaml"));
    ASSERT_TRUE(rig) << rig.error().message;
    const scene::CameraModel &L = rig->left, &R = rig->right;
    ASSERT_GT(L.P[0], 0);
    EXPECT_LT(R.P[3], 0) << "the right P has the baseline (Tx < 0)";
    EXPECT_DOUBLE_EQ(R.P[2], L.P[2]) << "disparity 0 at infinity";
    const cv::Matx33d Rl(L.R.data()), Rr(R.R.data()), Rm(rig->R_right_left.data());
    EXPECT_LT(cv::norm(Rr * Rm * Rl.t() - cv::Matx33d::eye()), 1e-9)
        << "both rectified frames are one frame";
    const std::array<double, 9> I{1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (std::string(keep) != " --keep-left 5") {
      EXPECT_FALSE(kept);
      EXPECT_GT(rotation_diff_deg(L.R, I), 0.5) << "the left camera turned onto the baseline";
    } else {
      EXPECT_TRUE(kept) << out_;
      EXPECT_EQ(L.R, I);
      EXPECT_EQ((std::array<double, 12>{L.K[0], 0, L.K[2], 0, 0, L.K[4], L.K[5], 0, 0, 0, 1, 0}),
                L.P);
    }
    auto from_file = Rectifier::create(*rig);
    auto from_cams = Rectifier::create_from_cameras(L, R);
    ASSERT_TRUE(from_file) << from_file.error().message;
    ASSERT_TRUE(from_cams) << from_cams.error().message;
    EXPECT_EQ(from_file->geometry().focal_px, L.P[0]);
    EXPECT_EQ(from_file->geometry().doffs_px, 0.0);
    const cv::Mat l = cv::imread((*pairs_)[0].first), r = cv::imread((*pairs_)[0].second);
    cv::Mat l1, r1, l2, r2;
    ASSERT_TRUE(from_file->rectify(l, r, &l1, &r1));
    ASSERT_TRUE(from_cams->rectify(l, r, &l2, &r2));
    EXPECT_EQ(cv::norm(l1, l2, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(r1, r2, cv::NORM_INF), 0);

    rc = run("--left '" + (*pairs_)[0].first + "' --right '" + (*pairs_)[0].second +
             "' --calibration '" + path("rig.yaml") + "' --disparity-out '" + path("file.pfm") +
             "'");
    ASSERT_TRUE(rc == 0 || rc == 3) << rc << " " << err_;
    auto d_self = scene::read_pfm(path("self.pfm"));
    auto d_file = scene::read_pfm(path("file.pfm"));
    ASSERT_TRUE(d_self && d_file);
    expect_same_map(*d_self, *d_file, "disparity");
  }
}

// The live graph on the file: camera_grabber publishes its cameras (with their R and P) on
// /camera/<side>/calibration and the first pair's images, stereo_depth in bus mode (no
// calibration file of its own) rectifies with them and publishes the depth map that the
// offline run wrote for the same pair. (Before the file carried a rectification, the
// topics had no P and stereo_depth refused them.)
TEST_F(StereoDepthSelfCalCli, TheFileDrivesTheGrabberAndTheBusNodeToTheSameDepth) {
  using namespace std::chrono_literals;
  const int rc =
      run(selfcal(4) + " --baseline 0.2 --calibration-out '" + path("rig.yaml") +
          "' --disparity-out '" + path("d.pfm") + "' --depth-out '" + path("z.pfm") + "'");
  ASSERT_TRUE(rc == 0 || rc == 3) << rc << " " << err_;
  auto offline = scene::read_pfm(path("z.pfm"));
  ASSERT_TRUE(offline) << offline.error().message;

  const std::string graph = "selfcal_bus_" + std::to_string(::getpid());
  // First, so that it runs last (DeadSegmentsCleaner).
  test_support::DeadSegmentsCleaner clean{graph};
  auto n = test_support::make_test_node(graph, "selfcal_bus_test");
  ASSERT_TRUE(n);
  cv::Mat depth;
  auto sub = n->subscribe<foxglove::RawImage>("/stereo/depth",
                                              [&](const foxglove::RawImage& m, const bus::Sample&) {
                                                auto v = convert::image_view(m);
                                                ASSERT_TRUE(v);
                                                if (depth.empty()) depth = v->clone();
                                              });
  ASSERT_TRUE(sub) << sub.error().message;
  const std::string bin = ARGRAPH_BIN_DIR;
  test_support::GraphProcess stereo({bin + "/stereo_depth", "--param", "publish_mesh=false"}, graph,
                                    path("stereo_depth.log"));
  test_support::GraphProcess grabber(
      {bin + "/camera_grabber", "--param",
       "source=stereo:" + (*pairs_)[0].first + "," + (*pairs_)[0].second, "--param",
       "calibration=" + path("rig.yaml"), "--param", "wait_for_subscribers_s=30", "--param",
       "frame_rate_hz=5", "--frames", "5"},
      graph, path("grabber.log"));
  ASSERT_GT(stereo.pid(), 0);
  ASSERT_GT(grabber.pid(), 0);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (depth.empty() && std::chrono::steady_clock::now() < deadline) (void)n->spin_once(50ms);
  ASSERT_FALSE(depth.empty()) << "no /stereo/depth within 60 s; stereo_depth: " << stereo.output();
  ASSERT_EQ(depth.size(), offline->size());
  expect_same_map(depth, *offline, "depth");
  EXPECT_EQ(grabber.wait_exit(), 0) << grabber.output();
  EXPECT_EQ(stereo.stop(), 0);
}

TEST_F(StereoDepthSelfCalCli, BadUsageIsRefusedWithTheReason) {
  const std::string out = " --calibration-out '" + path("rig.yaml") + "'";
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --chessboard 9x6:0.025" + out), 2);
  EXPECT_NE(err_.find("exactly one scale"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + out), 2);
  EXPECT_NE(err_.find("exactly one scale"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --chessboard 9x6" + out), 2);
  EXPECT_NE(err_.find("COLSxROWS:SQUARE_M"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline -1" + out), 2);
  EXPECT_NE(err_.find("--baseline needs a length"), std::string::npos) << err_;
  EXPECT_EQ(run("--self-calibrate" + pair_args(2) + " --baseline 0.1" + out), 2);
  EXPECT_NE(err_.find("--intrinsics"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1"), 2);
  EXPECT_NE(err_.find("--calibration-out"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --left '" + (*pairs_)[3].first + "' --baseline 0.1" + out), 2);
  EXPECT_NE(err_.find("3 --left but 2 --right"), std::string::npos) << err_;
  EXPECT_EQ(run(pair_args(2) + " --calibration '" + path("intrinsics.yaml") +
                "' --disparity-out '" + path("d.pfm") + "'"),
            2);
  EXPECT_NE(err_.find("several pairs are for --self-calibrate"), std::string::npos) << err_;
  EXPECT_EQ(run(pair_args(1) + " --calibration '" + path("intrinsics.yaml") +
                "' --disparity-out '" + path("d.pfm") + "' --baseline 0.1"),
            2);
  EXPECT_NE(err_.find("need --self-calibrate"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --keep-left -1" + out), 2);
  EXPECT_NE(err_.find("--keep-left needs a bound in pixels >= 0"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --keep-left 1px" + out), 2);
  EXPECT_NE(err_.find("got '1px'"), std::string::npos) << err_;
  EXPECT_EQ(run(pair_args(1) + " --calibration '" + path("intrinsics.yaml") +
                "' --disparity-out '" + path("d.pfm") + "' --keep-left 0.5"),
            2);
  EXPECT_NE(err_.find("--keep-left, --dense-iterations and --baseline need"), std::string::npos)
      << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --dense-iterations 11" + out), 2);
  EXPECT_NE(err_.find("--dense-iterations wants 0 to 10 rounds, got 11"), std::string::npos)
      << err_;
  EXPECT_EQ(run(pair_args(1) + " --calibration '" + path("intrinsics.yaml") +
                "' --disparity-out '" + path("d.pfm") + "' --dense-iterations 2"),
            2);
  EXPECT_NE(err_.find("--dense-iterations and --baseline need"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --interpolation nearest" + out), 2);
  EXPECT_NE(err_.find("--interpolation must be 'linear', 'cubic' or 'lanczos', got 'nearest'"),
            std::string::npos)
      << err_;
  EXPECT_FALSE(std::ifstream(path("rig.yaml")).good()) << "nothing is written on bad usage";
}

// --marker's own usage errors (the rendered-marker runs are stereo_depth_marker_cli_test's).
TEST_F(StereoDepthSelfCalCli, BadMarkerUsageIsRefusedWithTheReason) {
  const std::string out = " --calibration-out '" + path("rig.yaml") + "'";
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --marker DICT_6X6_250:23:0.05" + out), 2);
  EXPECT_NE(err_.find("exactly one scale"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --chessboard 9x6:0.025 --marker DICT_6X6_250:23:0.05" + out), 2);
  EXPECT_NE(err_.find("exactly one scale"), std::string::npos) << err_;
  for (const char* bad : {"DICT_6X6_250:23", "DICT_6X6_250:x:0.05", "DICT_6X6_250:23:0", ":23:0.05",
                          "DICT_6X6_250:-1:0.05", "DICT_6X6_250:23:0.05m"}) {
    EXPECT_EQ(run(selfcal(2) + " --marker '" + bad + "'" + out), 2) << bad;
    EXPECT_NE(err_.find("--marker needs DICT:ID:SIZE_M"), std::string::npos) << bad << ": " << err_;
    EXPECT_NE(err_.find(bad), std::string::npos) << bad << ": " << err_;
  }
  EXPECT_EQ(run(selfcal(2) + " --marker DICT_7X7_9:1:0.05" + out), 2);
  EXPECT_NE(err_.find("unknown dictionary 'DICT_7X7_9'"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --marker DICT_4X4_50:50:0.05" + out), 2);
  EXPECT_NE(err_.find("marker id 50 is outside DICT_4X4_50"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --marker DICT_4X4_50:3:0.05 --marker DICT_4X4_50:3:0.04" + out), 2);
  EXPECT_NE(err_.find("marker id 3 is used twice"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --marker DICT_4X4_50:3:0.05 --marker-refinement edges" + out), 2);
  EXPECT_NE(err_.find("--marker-refinement: corner_refinement 'edges'"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --marker-refinement apriltag" + out), 2);
  EXPECT_NE(err_.find("--marker-refinement needs --marker"), std::string::npos) << err_;
  EXPECT_EQ(run(selfcal(2) + " --baseline 0.1 --refine-rig-pose" + out), 2);
  EXPECT_NE(err_.find("--refine-rig-pose needs a target"), std::string::npos) << err_;
  EXPECT_EQ(run(pair_args(1) + " --calibration '" + path("intrinsics.yaml") +
                "' --disparity-out '" + path("d.pfm") + "' --marker DICT_4X4_50:3:0.05"),
            2);
  EXPECT_NE(err_.find("need --self-calibrate"), std::string::npos) << err_;
  EXPECT_FALSE(std::ifstream(path("rig.yaml")).good()) << "nothing is written on bad usage";
}

// The opencv-doc pairs show a chessboard, no marker.
TEST_F(StereoDepthSelfCalCli, AMarkerNotInAnyPairIsAnInputErrorNamingIt) {
  EXPECT_EQ(run(selfcal(2) + " --marker DICT_6X6_250:23:0.05 --calibration-out '" +
                path("rig.yaml") + "'"),
            1);
  EXPECT_NE(err_.find("marker(s) DICT_6X6_250:23 not found in both images of any of the 2 pair(s)"),
            std::string::npos)
      << err_;
  EXPECT_NE(err_.find("left01.jpg"), std::string::npos) << err_;
  EXPECT_FALSE(std::ifstream(path("rig.yaml")).good()) << "nothing is written on failure";
}

TEST_F(StereoDepthSelfCalCli, ABoardNotFoundInAnyPairIsAnInputErrorNamingTheImages) {
  EXPECT_EQ(run(selfcal(2) + " --chessboard 12x11:0.02 --calibration-out '" + path("rig.yaml") +
                "' --json"),
            1);
  EXPECT_NE(err_.find("chessboard 12x11 (inner corners) not found"), std::string::npos) << err_;
  EXPECT_NE(err_.find("left01.jpg"), std::string::npos) << err_;
  EXPECT_NE(out_.find("\"status\":\"error\""), std::string::npos) << out_;
  EXPECT_FALSE(std::ifstream(path("rig.yaml")).good()) << "nothing is written on failure";
}

TEST_F(StereoDepthSelfCalCli, ImagesOfAnotherSizeThanTheIntrinsicsAreRefused) {
  const cv::Mat small = cv::imread((*pairs_)[0].first)(cv::Rect(0, 0, 320, 240)).clone();
  ASSERT_TRUE(cv::imwrite(path("l.png"), small));
  ASSERT_TRUE(cv::imwrite(path("r.png"), small));
  EXPECT_EQ(run("--self-calibrate --left '" + path("l.png") + "' --right '" + path("r.png") +
                "' --intrinsics '" + path("intrinsics.yaml") + "' --baseline 0.1 " +
                "--calibration-out '" + path("rig.yaml") + "'"),
            1);
  EXPECT_NE(err_.find("320x240"), std::string::npos) << err_;
  EXPECT_NE(err_.find("640x480"), std::string::npos) << err_;
}

}  // namespace
}  // namespace argraph::stereo
