// Chessboard targets in a marker scene: parsing, synthetic views with ground truth (every
// in-plane turn of the camera gives the same corner numbering), and the opencv-doc
// left/right images (9x6 inner corners) through the tracker.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <argraph/calib/intrinsics.h>
#include <argraph/calib/markers.h>
#include <argraph/calib/synthetic.h>

#include "synthetic_points.h"
#include "test_data.h"

namespace argraph::calib {
namespace {

using testing::make_pose;

TEST(ChessboardTarget, ParsesNextToMarkers) {
  auto s = parse_marker_scene(
      "dictionary: DICT_6X6_250\n"
      "objects:\n"
      "  - {name: m3, type: marker, id: 3, size_m: 0.05, T_world_object: \"0.3,0,0,0,0,0,1\"}\n"
      "  - {name: cb, type: chessboard, cols: 9, rows: 6, square_m: 0.025, T_world_object: "
      "\"0,0,0,1,0,0,0\"}\n");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 2u);
  const auto& cb = s->objects[1];
  EXPECT_EQ(cb.kind, MarkerObjectKind::kChessboard);
  EXPECT_EQ(cb.cols, 9);
  EXPECT_EQ(cb.rows, 6);
  EXPECT_DOUBLE_EQ(cb.square_m, 0.025);
  EXPECT_NEAR(cb.T_world_object.linear()(1, 1), -1.0, 1e-12);  // half turn about x
}

TEST(ChessboardTarget, MissingFieldIsNamed) {
  auto s =
      parse_marker_scene("objects:\n  - {name: cb, type: chessboard, cols: 9, square_m: 0.025}\n");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, Error::kParse);
  EXPECT_NE(s.error().message.find("'rows'"), std::string::npos) << s.error().message;
}

TEST(ChessboardTarget, HalfTurnSymmetricBoardIsRejected) {
  auto s = parse_marker_scene(
      "objects:\n  - {name: cb, type: chessboard, cols: 8, rows: 6, square_m: 0.03}\n");
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("half turn"), std::string::npos) << s.error().message;
}

TEST(ChessboardTarget, MovingChessboardIsRejected) {
  auto s = parse_marker_scene(
      "objects:\n  - {name: cb, type: chessboard, cols: 9, rows: 6, square_m: 0.03, moving: "
      "true}\n");
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("static"), std::string::npos) << s.error().message;
}

MarkerScene chessboard_scene(bool with_markers) {
  MarkerScene s;
  MarkerObject cb;
  cb.name = "cb";
  cb.kind = MarkerObjectKind::kChessboard;
  cb.cols = 9;
  cb.rows = 6;
  cb.square_m = 0.03;
  // Board frame: z into the board; turn it so that its face looks up world +z, centred.
  cb.T_world_object = make_pose(M_PI, 0, 0, -0.12, 0.075, 0);
  s.objects.push_back(cb);
  if (with_markers) {
    for (int i = 0; i < 2; ++i) {
      MarkerObject m;
      m.name = "m" + std::to_string(i);
      m.id = 20 + i;
      m.size_m = 0.05;
      m.T_world_object = make_pose(0, 0, 0, -0.1 + 0.2 * i, 0.165, 0);
      s.objects.push_back(m);
    }
  }
  return s;
}

TEST(ChessboardTarget, SyntheticViewsGiveTheTruePoseAtEveryRoll) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  for (bool with_markers : {false, true}) {
    const MarkerScene scene = chessboard_scene(with_markers);
    auto tracker = MarkerTracker::create(scene, cam);
    ASSERT_TRUE(tracker) << tracker.error().message;
    int k = 0;
    // Rolls of a quarter and a half turn flip the detector's own corner order.
    for (double roll : {0.0, 0.4, M_PI / 2, 2.5, M_PI, -M_PI / 2}) {
      for (const Eigen::Vector3d& eye :
           {Eigen::Vector3d(0.05, 0.02, 0.55), Eigen::Vector3d(-0.15, 0.12, 0.5)}) {
        const scene::Pose T_world_camera = testing::look_at(eye, {0, 0, 0}, roll);
        SyntheticViewOptions so;
        so.noise_sigma = 2.0;
        so.seed = 11 + k++;
        auto img = render_marker_scene(scene, cam, T_world_camera.inverse(), so);
        ASSERT_TRUE(img) << img.error().message;
        tracker->reset();
        auto e = tracker->estimate(*img);
        ASSERT_TRUE(e) << "roll " << roll << ": " << e.error().message;
        ASSERT_EQ(e->chessboards.size(), 1u);
        EXPECT_EQ(e->chessboards[0].corners_px.size(), 54u);
        // With markers: the board's corners and those of at least one marker, in one fit.
        EXPECT_GE(e->num_points, 54 + (with_markers ? 4 : 0));
        const double rot = rotation_error_deg(e->T_camera_world, T_world_camera.inverse());
        const double tr = translation_error_m(e->T_camera_world.inverse(), T_world_camera);
        EXPECT_LE(rot, 0.3) << "roll " << roll << " eye " << eye.transpose();
        EXPECT_LE(tr, 0.005 * eye.norm()) << "roll " << roll << " eye " << eye.transpose();
        EXPECT_LT(e->rms_px, 0.5);
      }
    }
  }
}

TEST(ChessboardTarget, ImageWithoutTheBoardIsBoardNotFound) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  auto tracker = MarkerTracker::create(chessboard_scene(false), cam);
  ASSERT_TRUE(tracker);
  cv::Mat blank(480, 640, CV_8U, cv::Scalar(128));
  auto e = tracker->estimate(blank);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, Error::kBoardNotFound);
}

// The opencv-doc chessboard images through the tracker: the camera calibrated from the same
// images, the board as the world (9x6, 25 mm squares: the scale is arbitrary).
struct DocSide {
  scene::CameraModel camera;
  std::vector<std::optional<CameraPoseEstimate>> poses;  // per image 01..14
};

DocSide track_doc_side(const char* side) {
  DocSide out;
  auto cal = calibrate_intrinsics(testing::doc_views(side));
  EXPECT_TRUE(cal) << cal.error().message;
  if (!cal) return out;
  out.camera = cal->camera;
  MarkerScene scene;
  MarkerObject cb;
  cb.name = "board";
  cb.kind = MarkerObjectKind::kChessboard;
  cb.cols = 9;
  cb.rows = 6;
  cb.square_m = 0.025;
  scene.objects.push_back(cb);
  auto tracker = MarkerTracker::create(scene, out.camera);
  EXPECT_TRUE(tracker) << tracker.error().message;
  if (!tracker) return out;
  for (const auto& path : testing::doc_images(side)) {
    cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) {  // the package has no left10 / right10
      out.poses.push_back(std::nullopt);
      continue;
    }
    tracker->reset();
    auto e = tracker->estimate(img);
    std::vector<cv::Point2f> found;
    const bool opencv_finds = cv::findChessboardCorners(
        img, cv::Size(9, 6), found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    EXPECT_EQ(bool(e), opencv_finds) << path << ": " << (e ? "" : e.error().message);
    out.poses.push_back(e ? std::optional<CameraPoseEstimate>(std::move(*e)) : std::nullopt);
  }
  return out;
}

TEST(ChessboardTarget, OpencvDocImagesGivePosesThatAgreeWithSolvePnP) {
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  for (const char* side : {"left", "right"}) {
    const DocSide d = track_doc_side(side);
    ASSERT_EQ(d.poses.size(), 14u);
    const cv::Mat K =
        (cv::Mat_<double>(3, 3) << d.camera.K[0], d.camera.K[1], d.camera.K[2], d.camera.K[3],
         d.camera.K[4], d.camera.K[5], d.camera.K[6], d.camera.K[7], d.camera.K[8]);
    const cv::Mat D(d.camera.D, true);
    std::vector<cv::Point3f> board;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 9; ++c) board.emplace_back(c * 0.025f, r * 0.025f, 0.f);
    int found = 0;
    for (size_t i = 0; i < d.poses.size(); ++i) {
      if (!d.poses[i]) continue;
      ++found;
      const auto& e = *d.poses[i];
      ASSERT_EQ(e.chessboards.size(), 1u);
      // solvePnP (Levenberg-Marquardt, plain least squares) on the same corners, less those
      // the registration found to be outliers (residual above max(3 px, 3 sigma)).
      const auto& corners = e.chessboards[0].corners_px;
      ASSERT_EQ(corners.size(), 54u);
      ASSERT_EQ(e.registration.inliers.size(), 54u);
      std::vector<cv::Point3f> obj;
      std::vector<cv::Point2f> px;
      for (size_t k = 0; k < corners.size(); ++k) {
        if (!e.registration.inliers[k]) continue;
        obj.push_back(board[k]);
        px.emplace_back(float(corners[k].x()), float(corners[k].y()));
      }
      EXPECT_GE(px.size(), 50u) << side << i + 1;
      cv::Mat rvec, tvec;
      ASSERT_TRUE(cv::solvePnP(obj, px, K, D, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE));
      cv::Mat R;
      cv::Rodrigues(rvec, R);
      scene::Pose T = scene::Pose::Identity();
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) T.linear()(a, b) = R.at<double>(a, b);
        T.translation()(a) = tvec.at<double>(a);
      }
      const double rot = rotation_error_deg(e.T_camera_world, T);
      const double tr = translation_error_m(e.T_camera_world, T);
      std::printf(
          "%s%02zu: %zu of 54 corners, rms %.3f px, vs solvePnP rot %.5f deg, trans %.5f mm "
          "(distance %.1f mm)\n",
          side, i + 1, px.size(), e.rms_px, rot, 1e3 * tr, 1e3 * T.translation().norm());
      EXPECT_LT(e.rms_px, 0.5) << side << i + 1;
      EXPECT_LT(rot, 0.01) << side << i + 1;
      EXPECT_LT(tr, 1e-4 * T.translation().norm()) << side << i + 1;
      // Board seen from its front: the board's z axis points away from the camera.
      EXPECT_GT(e.T_camera_world.linear()(2, 2), 0.0) << side << i + 1;
    }
    EXPECT_GE(found, 12) << side;  // 13 images in the package, all with the board
  }
}

TEST(ChessboardTarget, OpencvDocPairsNumberTheBoardAlikeInEveryImage) {
  // The rig is rigid: T_right_left = T_right_world * T_left_world^-1 is the same for every
  // pair, which holds only if each image numbers the corners the same way (a half turn in
  // one image would move that pair's board frame by centimetres and 180 degrees).
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const DocSide l = track_doc_side("left"), r = track_doc_side("right");
  ASSERT_EQ(l.poses.size(), 14u);
  ASSERT_EQ(r.poses.size(), 14u);
  std::vector<scene::Pose> rel;
  for (size_t i = 0; i < 14; ++i)
    if (l.poses[i] && r.poses[i])
      rel.push_back(r.poses[i]->T_camera_world * l.poses[i]->T_camera_world.inverse());
  ASSERT_GE(rel.size(), 10u);
  const double baseline = rel[0].translation().norm();
  for (size_t i = 1; i < rel.size(); ++i) {
    const double rot = rotation_error_deg(rel[i], rel[0]), tr = translation_error_m(rel[i], rel[0]);
    std::printf("pair %zu vs pair 0: rotation %.3f deg, baseline %.2f %% of %.1f mm\n", i, rot,
                100 * tr / baseline, 1e3 * baseline);
    // Single-view poses at ~0.35 m: a few mm of depth error; a half turn would be ~200 mm.
    EXPECT_LT(rot, 1.0) << "pair " << i;
    EXPECT_LT(tr, 0.1 * baseline) << "pair " << i;
  }
}

}  // namespace
}  // namespace argraph::calib
