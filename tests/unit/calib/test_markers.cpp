#include <argraph/calib/markers.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <argraph/calib/intrinsics.h>
#include <argraph/calib/synthetic.h>

#include "synthetic_points.h"
#include "test_data.h"

namespace argraph::calib {
namespace {

using testing::aruco_dir;
using testing::make_pose;

// Reads an OpenCV camera yml of the tutorial data; the files carry no image size.
scene::CameraModel tutorial_camera(const std::string& file, const cv::Mat& image) {
  auto c = scene::read_camera_model(aruco_dir() + "/" + file);
  EXPECT_TRUE(c) << c.error().message;
  scene::CameraModel cam = c ? c.value() : scene::CameraModel{};
  if (cam.width_px <= 0) cam.width_px = image.cols;
  if (cam.height_px <= 0) cam.height_px = image.rows;
  return cam;
}

MarkerScene charuco_scene() {
  MarkerScene s;
  MarkerObject o;
  o.name = "charuco";
  o.kind = MarkerObjectKind::kCharuco;
  o.squares_x = 5;
  o.squares_y = 7;
  o.square_m = 0.04;
  o.marker_m = 0.02;
  s.objects.push_back(o);
  return s;
}

TEST(MarkerScene, ParsesAllThreeObjectKinds) {
  auto s = parse_marker_scene(R"(
dictionary: DICT_6X6_250
objects:
  - {name: m23, type: marker, id: 200, size_m: 0.05, T_world_object: "1,0,0,0,0,0,1"}
  - {name: grid, type: grid_board, markers_x: 2, markers_y: 2, marker_m: 0.04, separation_m: 0.01, first_id: 100}
  - {name: ch, type: charuco, squares_x: 5, squares_y: 7, square_m: 0.04, marker_m: 0.02}
)");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 3u);
  EXPECT_EQ(s->objects[0].kind, MarkerObjectKind::kMarker);
  EXPECT_DOUBLE_EQ(s->objects[0].T_world_object.translation().x(), 1.0);
  EXPECT_EQ(s->objects[1].first_id, 100);
  EXPECT_EQ(s->objects[2].kind, MarkerObjectKind::kCharuco);
}

TEST(MarkerScene, DuplicateMarkerIdsAreAnError) {
  auto s = parse_marker_scene(R"(
objects:
  - {type: marker, id: 3, size_m: 0.05}
  - {type: grid_board, markers_x: 2, markers_y: 2, marker_m: 0.04, separation_m: 0.01}
)");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, Error::kParse);
  EXPECT_NE(s.error().message.find("used twice"), std::string::npos) << s.error().message;
}

TEST(MarkerScene, MissingFieldIsNamed) {
  auto s = parse_marker_scene("objects:\n  - {type: marker, id: 3}\n");
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("size_m"), std::string::npos) << s.error().message;
}

TEST(MarkerScene, CornerRefinementIsReadAndCheckedSoIsAnUnknownOne) {
  auto s = parse_marker_scene("corner_refinement: apriltag\nobjects:\n  - {type: marker, id: 3, size_m: 0.1}\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->corner_refinement, "apriltag");
  auto bad = parse_marker_scene("corner_refinement: sharpest\nobjects:\n  - {type: marker, id: 3, size_m: 0.1}\n");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("corner_refinement 'sharpest': expected none, subpix, contour or apriltag"),
            std::string::npos)
      << bad.error().message;
}

TEST(MarkerScene, UnknownDictionaryIsAnError) {
  auto s = parse_marker_scene("dictionary: DICT_9X9\nobjects:\n  - {type: marker, id: 3, size_m: 0.1}\n");
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("DICT_9X9"), std::string::npos);
}

TEST(MarkerTracker, DetectsTheSixMarkersOfTheTutorialPhoto) {
  if (aruco_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR not set";
  cv::Mat img = cv::imread(aruco_dir() + "/singlemarkersoriginal.jpg");
  ASSERT_FALSE(img.empty());
  MarkerScene scene;
  for (int id : {23, 40, 62, 98, 124, 203}) {
    MarkerObject o;
    o.id = id;
    o.size_m = 0.05;
    o.T_world_object.translation().x() = 0.1 * id;  // arbitrary; only detection is checked
    scene.objects.push_back(o);
  }
  auto t = MarkerTracker::create(scene, tutorial_camera("tutorial_camera_params.yml", img));
  ASSERT_TRUE(t) << t.error().message;
  auto d = t->detect(img);
  ASSERT_TRUE(d) << d.error().message;
  std::set<int> ids;
  for (const auto& m : *d) ids.insert(m.id);
  EXPECT_EQ(ids, (std::set<int>{23, 40, 62, 98, 124, 203}));
}

// The ChArUco photos: our T_camera_world agrees with OpenCV's estimatePoseCharucoBoard.
TEST(MarkerTracker, ChArUcoPhotosGiveOpenCvsBoardPose) {
  if (aruco_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR not set";
  for (const char* name : {"img_00.jpg", "img_01.jpg", "img_02.jpg", "img_03.jpg", "chocclusion_original.jpg"}) {
    cv::Mat img = cv::imread(aruco_dir() + "/" + name);
    ASSERT_FALSE(img.empty()) << name;
    const auto cam = tutorial_camera("tutorial_camera_charuco.yml", img);
    auto t = MarkerTracker::create(charuco_scene(), cam);
    ASSERT_TRUE(t) << t.error().message;
    auto e = t->estimate(img);
    ASSERT_TRUE(e) << name << ": " << e.error().message;
    EXPECT_LT(e->rms_px, 1.0) << name;
    EXPECT_GT(e->quality, 0.5) << name;
    // OpenCV's own estimate.
    auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
    auto board = cv::aruco::CharucoBoard::create(5, 7, 0.04f, 0.02f, dict);
    std::vector<std::vector<cv::Point2f>> mc;
    std::vector<int> mid;
    auto params = cv::aruco::DetectorParameters::create();
    params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
    cv::aruco::detectMarkers(img, dict, mc, mid, params);
    cv::Mat cc, cid;
    cv::Mat K(3, 3, CV_64F, const_cast<double*>(cam.K.data())), D(1, 5, CV_64F, const_cast<double*>(cam.D.data()));
    cv::aruco::interpolateCornersCharuco(mc, mid, img, board, cc, cid, K, D);
    cv::Vec3d rvec, tvec;
    ASSERT_TRUE(cv::aruco::estimatePoseCharucoBoard(cc, cid, board, K, D, rvec, tvec)) << name;
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    scene::Pose T = scene::Pose::Identity();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T.linear()(i, j) = R.at<double>(i, j);
      T.translation()(i) = tvec[i];
    }
    const double dist = T.translation().norm();
    std::printf("%s: %d points, rms %.3f px, vs OpenCV: %.3f deg, %.3f %% of %.3f m\n", name, e->num_points,
                e->rms_px, rotation_error_deg(e->T_camera_world, T),
                100 * translation_error_m(e->T_camera_world, T) / dist, dist);
    EXPECT_LT(rotation_error_deg(e->T_camera_world, T), 0.5) << name;
    EXPECT_LT(translation_error_m(e->T_camera_world, T), 0.01 * dist) << name;
  }
}

TEST(MarkerTracker, GridBoardImageGivesAFrontalPose) {
  if (aruco_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR not set";
  cv::Mat img = cv::imread(aruco_dir() + "/board.jpg", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  MarkerScene scene;
  MarkerObject o;
  o.kind = MarkerObjectKind::kGridBoard;
  o.markers_x = 5;
  o.markers_y = 7;
  o.marker_m = 0.04;
  o.separation_m = 0.01;
  scene.objects.push_back(o);
  // A made-up pinhole camera: the image is a flat rendering of the board.
  auto cam = scene::CameraModel::pinhole(img.cols, img.rows, 800, 800, img.cols / 2.0, img.rows / 2.0);
  auto t = MarkerTracker::create(scene, cam);
  ASSERT_TRUE(t) << t.error().message;
  auto e = t->estimate(img);
  ASSERT_TRUE(e) << e.error().message;
  EXPECT_EQ(e->markers.size(), 35u);
  EXPECT_EQ(e->num_points, 140);
  EXPECT_LT(e->rms_px, 0.5);
  // Seen straight on: the board normal (z) points at the camera.
  const Eigen::Vector3d z = e->T_camera_world.linear().col(2);
  EXPECT_LT(std::acos(std::abs(z.z())) * 180 / M_PI, 1.0);
}

TEST(MarkerTracker, CalibratesFromTheChArUcoPhotos) {
  if (aruco_dir().empty()) GTEST_SKIP() << "ARGRAPH_DATA_DIR not set";
  auto board = parse_board("charuco:5x7:0.04:0.02:DICT_6X6_250");
  ASSERT_TRUE(board);
  std::vector<std::string> paths;
  for (const char* n : {"img_00.jpg", "img_01.jpg", "img_02.jpg", "img_03.jpg"}) paths.push_back(aruco_dir() + "/" + n);
  auto views = detect_board_in_files(paths, *board, {}, nullptr);
  ASSERT_EQ(views.size(), 4u);
  IntrinsicsOptions o;
  o.min_views = 4;
  auto r = calibrate_intrinsics(views, o);
  ASSERT_TRUE(r) << r.error().message;
  std::printf("ChArUco calibration: rms %.3f fx %.1f fy %.1f (tutorial file: 452.5, 456.8, 0.18 px)\n",
              r->summary.rms_px, r->camera.fx(), r->camera.fy());
  EXPECT_NEAR(r->camera.fx(), 452.5, 0.03 * 452.5);
  EXPECT_NEAR(r->camera.fy(), 456.8, 0.03 * 456.8);
  EXPECT_LT(r->summary.rms_px, 0.5);
}

// Synthetic views with ground truth: rendered boards, image noise; the accuracy bar of the
// issue is <= 0.3 deg and <= 0.5 % of the distance.
struct SyntheticCase {
  const char* name;
  MarkerScene scene;
};

std::vector<SyntheticCase> synthetic_cases() {
  std::vector<SyntheticCase> cases;
  {
    MarkerScene s;
    MarkerObject o;
    o.kind = MarkerObjectKind::kGridBoard;
    o.markers_x = 4;
    o.markers_y = 3;
    o.marker_m = 0.05;
    o.separation_m = 0.015;
    // cv::aruco 4.6 boards have y down and z into the board: flip so the face looks up +z.
    o.T_world_object = make_pose(M_PI, 0, 0, -0.12, 0.09, 0);
    s.objects.push_back(o);
    cases.push_back({"grid_board", s});
  }
  {
    MarkerScene s = charuco_scene();
    s.objects[0].T_world_object = make_pose(M_PI, 0, 0, -0.1, 0.14, 0);
    cases.push_back({"charuco", s});
  }
  {
    MarkerScene s;
    for (int i = 0; i < 4; ++i) {
      MarkerObject o;
      o.id = 10 + i;
      o.size_m = 0.06;
      o.T_world_object = make_pose(0, 0, 0.3 * i, (i % 2) * 0.16 - 0.08, (i / 2) * 0.16 - 0.08, 0.0);
      s.objects.push_back(o);
    }
    cases.push_back({"markers", s});
  }
  return cases;
}

TEST(MarkerTracker, SyntheticViewsMeetTheAccuracyBar) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  const std::vector<scene::Pose> T_world_camera = {
      testing::look_at({0, 0, 0.6}, {0, 0, 0}, 0.0), testing::look_at({0.15, 0.2, 0.5}, {0.01, 0.02, 0}, 0.3),
      testing::look_at({-0.25, -0.1, 0.45}, {0, 0, 0}, -0.5), testing::look_at({0.3, -0.2, 0.6}, {0.02, 0, 0}, 2.0)};
  for (const auto& c : synthetic_cases()) {
    auto tracker = MarkerTracker::create(c.scene, cam);
    ASSERT_TRUE(tracker) << tracker.error().message;
    for (size_t k = 0; k < T_world_camera.size(); ++k) {
      const scene::Pose truth = T_world_camera[k].inverse();  // T_camera_world
      SyntheticViewOptions so;
      so.noise_sigma = 3.0;
      so.seed = 7 + k;
      auto img = render_marker_scene(c.scene, cam, truth, so);
      ASSERT_TRUE(img) << img.error().message;
      tracker->reset();
      auto e = tracker->estimate(*img);
      ASSERT_TRUE(e) << c.name << " view " << k << ": " << e.error().message;
      const double dist = T_world_camera[k].translation().norm();
      const double rot = rotation_error_deg(e->T_camera_world, truth);
      const double tr = 100 * translation_error_m(e->T_camera_world, truth) / dist;
      // Corner noise actually achieved by detection: residuals of the true pose.
      std::printf("%s view %zu: %d points, rms %.3f px, rot %.4f deg, trans %.4f %%\n", c.name, k, e->num_points,
                  e->rms_px, rot, tr);
      EXPECT_LE(rot, 0.3) << c.name << " view " << k;
      EXPECT_LE(tr, 0.5) << c.name << " view " << k;
    }
  }
}

TEST(MarkerTracker, HalfPixelCornerNoiseMeetsTheAccuracyBar) {
  // Corners projected from the ground truth plus 0.5 px Gaussian noise, through the same
  // registration the tracker uses, over many trials.
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  const auto scene = synthetic_cases()[0].scene;  // grid board, 12 markers, 48 corners
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
  const auto& o = scene.objects[0];
  auto board = cv::aruco::GridBoard::create(o.markers_x, o.markers_y, o.marker_m, o.separation_m, dict);
  std::vector<Eigen::Vector3d> world;
  for (const auto& m : board->objPoints)
    for (const auto& p : m) world.push_back(o.T_world_object * Eigen::Vector3d(p.x, p.y, p.z));
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.5);
  const scene::Pose truth = testing::look_at({0.15, 0.2, 0.5}, {0.01, 0.02, 0}, 0.3).inverse();
  const double dist = truth.inverse().translation().norm();
  double worst_rot = 0, worst_tr = 0, ss_rot = 0, ss_tr = 0;
  const int trials = 100;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<Eigen::Vector2d> px;
    for (const auto& p : world) px.push_back(project_px(cam, truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
    auto r = register_landmarks(world, px, cam);
    ASSERT_TRUE(r) << r.error().message;
    const double rot = rotation_error_deg(r->T_camera_object, truth);
    const double tr = 100 * translation_error_m(r->T_camera_object, truth) / dist;
    worst_rot = std::max(worst_rot, rot);
    worst_tr = std::max(worst_tr, tr);
    ss_rot += rot * rot;
    ss_tr += tr * tr;
  }
  const double rms_rot = std::sqrt(ss_rot / trials), rms_tr = std::sqrt(ss_tr / trials);
  std::printf("0.5 px corner noise, %d trials, 48 corners at %.2f m: rot RMS %.4f (worst %.4f) deg, trans RMS %.4f "
              "(worst %.4f) %%\n", trials, dist, rms_rot, worst_rot, rms_tr, worst_tr);
  // The bar holds for the RMS (one-sigma) error; single trials exceed it (worst ~0.49 deg):
  // 48 corners over ~45 % of the image width are too few for it per trial. The next test
  // holds it in every trial with a board that fills more of the image.
  EXPECT_LE(rms_rot, 0.3);
  EXPECT_LE(rms_tr, 0.5);
  EXPECT_LE(worst_tr, 0.5);
}

TEST(MarkerTracker, HalfPixelCornerNoiseMeetsTheBarInEveryTrialWithABoardFillingTheImage) {
  // The bar per trial, not only as an RMS: a 5 x 4 grid board (6 cm markers, 80 corners,
  // 35 x 28 cm) seen obliquely from ~0.55 m fills ~60 % of the image width. The estimate is
  // the maximum-likelihood one (plain least squares over all corners after RANSAC), as
  // cv::solvePnP's Levenberg-Marquardt on the same corners shows: the error left is what
  // 0.5 px of noise on these corners allows, so only more or wider-spread corners lower it.
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
  const double marker = 0.06, sep = 0.012;
  auto board = cv::aruco::GridBoard::create(5, 4, marker, sep, dict);
  const double w = 5 * marker + 4 * sep, h = 4 * marker + 3 * sep;
  const scene::Pose T_world_board = make_pose(M_PI, 0, 0, -w / 2, h / 2, 0);
  std::vector<Eigen::Vector3d> world;
  std::vector<cv::Point3f> world_cv;
  for (const auto& m : board->objPoints)
    for (const auto& p : m) {
      world.push_back(T_world_board * Eigen::Vector3d(p.x, p.y, p.z));
      world_cv.emplace_back(float(world.back().x()), float(world.back().y()),
                            float(world.back().z()));
    }
  const scene::Pose truth = testing::look_at({0.12, 0.15, 0.5}, {0.0, 0.0, 0}, 0.3).inverse();
  const double dist = truth.inverse().translation().norm();
  double umin = 1e9, umax = -1e9;
  for (const auto& p : world) {
    const Eigen::Vector2d px = project_px(cam, truth * p);
    ASSERT_TRUE(px.x() > 0 && px.x() < 639 && px.y() > 0 && px.y() < 479)
        << "board leaves the image";
    umin = std::min(umin, px.x()), umax = std::max(umax, px.x());
  }
  const cv::Mat K = (cv::Mat_<double>(3, 3) << 600, 0, 319.5, 0, 600, 239.5, 0, 0, 1);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.5);
  double worst_rot = 0, worst_tr = 0, ss_rot = 0, ss_tr = 0, ss_rot_cv = 0;
  const int trials = 200;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<Eigen::Vector2d> px;
    std::vector<cv::Point2f> px_cv;
    for (const auto& p : world) {
      px.push_back(project_px(cam, truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
      px_cv.emplace_back(float(px.back().x()), float(px.back().y()));
    }
    auto r = register_landmarks(world, px, cam);
    ASSERT_TRUE(r) << r.error().message;
    const double rot = rotation_error_deg(r->T_camera_object, truth);
    const double tr =
        100 * translation_error_m(r->T_camera_object.inverse(), truth.inverse()) / dist;
    worst_rot = std::max(worst_rot, rot);
    worst_tr = std::max(worst_tr, tr);
    ss_rot += rot * rot;
    ss_tr += tr * tr;
    cv::Mat rvec, tvec, R;
    ASSERT_TRUE(
        cv::solvePnP(world_cv, px_cv, K, cv::Mat(), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE));
    cv::Rodrigues(rvec, R);
    scene::Pose T = scene::Pose::Identity();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) T.linear()(a, b) = R.at<double>(a, b);
    ss_rot_cv += std::pow(rotation_error_deg(T, truth), 2);
  }
  const double rms_rot = std::sqrt(ss_rot / trials), rms_tr = std::sqrt(ss_tr / trials);
  std::printf(
      "0.5 px corner noise, %d trials, 80 corners over %.0f px of width at %.2f m: rot RMS %.4f "
      "(worst %.4f, "
      "solvePnP RMS %.4f) deg, camera position RMS %.4f (worst %.4f) %% of the distance\n",
      trials, umax - umin, dist, rms_rot, worst_rot, std::sqrt(ss_rot_cv / trials), rms_tr,
      worst_tr);
  EXPECT_LE(worst_rot, 0.3);
  EXPECT_LE(worst_tr, 0.5);
  EXPECT_LE(rms_rot, 1.02 * std::sqrt(ss_rot_cv / trials));  // as good as OpenCV's LM
}

TEST(MarkerTracker, RefinesFromThePreviousPose) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  const auto c = synthetic_cases()[0];
  auto tracker = MarkerTracker::create(c.scene, cam);
  ASSERT_TRUE(tracker);
  const scene::Pose truth = testing::look_at({0.1, 0.05, 0.6}, {0, 0, 0}, 0.2).inverse();
  auto img = render_marker_scene(c.scene, cam, truth);
  ASSERT_TRUE(img);
  auto first = tracker->estimate(*img);
  ASSERT_TRUE(first);
  EXPECT_FALSE(first->from_prior);
  auto second = tracker->estimate(*img);
  ASSERT_TRUE(second);
  EXPECT_TRUE(second->from_prior);
  EXPECT_LT(rotation_error_deg(second->T_camera_world, first->T_camera_world), 1e-3);
}

TEST(MarkerTracker, TracksAMovingPointerAndItsTip) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  MarkerScene scene = synthetic_cases()[0].scene;  // static grid board
  MarkerObject pointer;
  pointer.name = "pointer";
  pointer.id = 100;
  pointer.size_m = 0.06;
  pointer.moving = true;
  pointer.p_object_tip_m = Eigen::Vector3d(0, -0.12, 0);
  pointer.T_world_object = make_pose(0.2, -0.3, 0.4, 0.18, 0.05, 0.05);  // where it is drawn
  scene.objects.push_back(pointer);
  auto tracker = MarkerTracker::create(scene, cam);
  ASSERT_TRUE(tracker) << tracker.error().message;
  const scene::Pose truth = testing::look_at({0.05, 0.1, 0.6}, {0.03, 0, 0}, 0.1).inverse();
  auto img = render_marker_scene(scene, cam, truth);
  ASSERT_TRUE(img) << img.error().message;
  auto e = tracker->estimate(*img);
  ASSERT_TRUE(e) << e.error().message;
  EXPECT_EQ(e->num_points, 48) << "the pointer is left out of the camera pose";
  EXPECT_LT(rotation_error_deg(e->T_camera_world, truth), 0.3);
  ASSERT_EQ(e->objects.size(), 1u);
  const auto& t = e->objects[0];
  EXPECT_EQ(t.name, "pointer");
  EXPECT_LT(rotation_error_deg(t.T_world_object, pointer.T_world_object), 1.0);
  ASSERT_TRUE(t.p_world_tip_m.has_value());
  EXPECT_LT((*t.p_world_tip_m - pointer.T_world_object * *pointer.p_object_tip_m).norm(), 0.005);
}

TEST(MarkerScene, ParsesAMovingPointerWithItsTip) {
  auto s = parse_marker_scene(
      "objects:\n  - {type: marker, id: 1, size_m: 0.1}\n"
      "  - {name: pointer, type: marker, id: 7, size_m: 0.03, moving: true, tip_m: [0, -0.1, 0.002]}\n");
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE(s->objects[1].moving);
  ASSERT_TRUE(s->objects[1].p_object_tip_m.has_value());
  EXPECT_DOUBLE_EQ(s->objects[1].p_object_tip_m->y(), -0.1);
  auto bad = parse_marker_scene("objects:\n  - {type: marker, id: 1, size_m: 0.1, tip_m: [0, 0, 0]}\n");
  EXPECT_FALSE(bad);
}

TEST(MarkerTracker, ImageWithoutSceneMarkersIsBoardNotFound) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  auto tracker = MarkerTracker::create(synthetic_cases()[0].scene, cam);
  ASSERT_TRUE(tracker);
  cv::Mat blank(480, 640, CV_8U, cv::Scalar(128));
  auto e = tracker->estimate(blank);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, Error::kBoardNotFound);
  auto empty = tracker->estimate(cv::Mat());
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().code, Error::kInvalidInput);
}

}  // namespace
}  // namespace argraph::calib
