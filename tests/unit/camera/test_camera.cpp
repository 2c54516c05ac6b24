#include <gtest/gtest.h>

#include <filesystem>

#include <argraph/camera/source.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::camera {
namespace {

const std::string kData = "/usr/share/doc/opencv-doc/examples/data/";

TEST(FileSource, StereoChessboardPairsShareOneStamp) {
  auto src = open_source("stereo:" + kData + "left0*.jpg," + kData + "right0*.jpg");
  ASSERT_TRUE(src) << src.error().message;
  EXPECT_EQ((*src)->views(), 2);
  int frames = 0;
  while (true) {
    auto r = (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const FrameView> v) {
      ASSERT_EQ(v.size(), 2u);
      EXPECT_EQ(v[0].stamp_ns, v[1].stamp_ns);
      EXPECT_EQ(v[0].width_px, 640);
      EXPECT_EQ(v[0].height_px, 480);
      EXPECT_EQ(v[1].width_px, 640);
    });
    if (!r) {
      EXPECT_EQ(r.error().code, CameraError::kEndOfStream) << r.error().message;
      break;
    }
    ++frames;
  }
  EXPECT_EQ(frames, 9);  // left01..09 / right01..09
}

TEST(FileSource, ContentMatchesTheFileOnDisk) {
  auto src = open_source("files:" + kData + "left01.jpg");
  ASSERT_TRUE(src) << src.error().message;
  cv::Mat expected = cv::imread(kData + "left01.jpg", cv::IMREAD_UNCHANGED);
  auto r = (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const FrameView> v) {
    cv::Mat got(v[0].height_px, v[0].width_px, expected.type(), const_cast<std::uint8_t*>(v[0].data),
                v[0].step_bytes);
    EXPECT_EQ(cv::norm(got, expected, cv::NORM_INF), 0);
  });
  ASSERT_TRUE(r) << r.error().message;
}

TEST(FileSource, LoopRestartsAtTheEnd) {
  SourceOptions o;
  o.loop = true;
  auto src = open_source("files:" + kData + "left01.jpg", o);
  ASSERT_TRUE(src);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE((*src)->grab(std::chrono::milliseconds(100), [](auto) {}));
  }
}

TEST(FileSource, NoMatchingFileIsNamed) {
  auto src = open_source("files:/nonexistent/*.png");
  ASSERT_FALSE(src);
  EXPECT_EQ(src.error().code, CameraError::kNotFound);
  EXPECT_NE(src.error().message.find("/nonexistent/*.png"), std::string::npos);
}

TEST(FileSource, StereoCountMismatchIsRejected) {
  auto src = open_source("stereo:" + kData + "left0*.jpg," + kData + "right01.jpg");
  ASSERT_FALSE(src);
  EXPECT_EQ(src.error().code, CameraError::kInvalidArgument);
}

TEST(OpenSource, UnknownKindListsTheKnownOnes) {
  auto src = open_source("gopro:0");
  ASSERT_FALSE(src);
  EXPECT_NE(src.error().message.find("aravis"), std::string::npos);
}

TEST(Convert, BayerRggbDemosaicsFlatColours) {
  // A flat orange image mosaicked as R G / G B, demosaicked back to rgb8.
  const int w = 16, h = 16;
  cv::Mat bayer(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      bayer.at<std::uint8_t>(y, x) = (y % 2 == 0) ? (x % 2 == 0 ? 200 : 100)   // R G
                                                  : (x % 2 == 0 ? 100 : 20);   // G B
  FrameView v{bayer.data, bayer.total(), w, h, std::size_t(w), "bayer_rggb8"};
  std::vector<std::uint8_t> out(w * h * 3);
  ASSERT_TRUE(convert(v, "rgb8", out, w * 3));
  const std::uint8_t* px = &out[(8 * w + 8) * 3];
  EXPECT_NEAR(px[0], 200, 2);
  EXPECT_NEAR(px[1], 100, 2);
  EXPECT_NEAR(px[2], 20, 2);
}

TEST(Convert, RejectsTooSmallFrames) {
  std::vector<std::uint8_t> in(10), out(300);
  FrameView v{in.data(), in.size(), 10, 10, 10, "mono8"};
  auto r = convert(v, "rgb8", out, 30);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, CameraError::kFrameError);
}

TEST(Aravis, InProcessFakeCameraDeliversFramesWithRisingStamps) {
  SourceOptions o;
  o.frame_rate_hz = 100;
  auto src = open_source("aravis:Fake_1", o);
  ASSERT_TRUE(src) << src.error().message;
  std::int64_t last = 0;
  int got = 0;
  for (int i = 0; i < 200 && got < 20; ++i) {
    auto r = (*src)->grab(std::chrono::milliseconds(1000), [&](std::span<const FrameView> v) {
      EXPECT_EQ(v[0].width_px, 512);
      EXPECT_EQ(v[0].height_px, 512);
      EXPECT_EQ(v[0].encoding, "mono8");
      EXPECT_GT(v[0].stamp_ns, last);
      last = v[0].stamp_ns;
      // The fake camera draws a moving pattern: the frame is not uniform.
      cv::Mat m(512, 512, CV_8UC1, const_cast<std::uint8_t*>(v[0].data));
      double lo, hi;
      cv::minMaxLoc(m, &lo, &hi);
      EXPECT_LT(lo, hi);
    });
    if (r) ++got;
  }
  EXPECT_EQ(got, 20);
}

TEST(Aravis, InProcessFakeHonoursRegionAndPixelFormat) {
  SourceOptions o;
  o.width_px = 320;
  o.height_px = 240;
  o.pixel_format = "RGB8";
  auto src = open_source("aravis:Fake_1", o);
  ASSERT_TRUE(src) << src.error().message;
  bool seen = false;
  for (int i = 0; i < 50 && !seen; ++i) {
    auto r = (*src)->grab(std::chrono::milliseconds(1000), [&](std::span<const FrameView> v) {
      EXPECT_EQ(v[0].width_px, 320);
      EXPECT_EQ(v[0].height_px, 240);
      EXPECT_EQ(v[0].encoding, "rgb8");
      EXPECT_GE(v[0].bytes, 320u * 240 * 3);
      seen = true;
    });
    (void)r;
  }
  EXPECT_TRUE(seen);
}

TEST(Aravis, UnknownDeviceSaysHowManyWereFound) {
  auto src = open_source("aravis:NoSuchCamera-42");
  ASSERT_FALSE(src);
  EXPECT_EQ(src.error().code, CameraError::kNotFound);
  EXPECT_NE(src.error().message.find("devices found"), std::string::npos) << src.error().message;
}

TEST(Libcamera, NoCameraGivesAPlainMessage) {
  auto src = open_source("libcamera:7");
  ASSERT_FALSE(src);
  EXPECT_EQ(src.error().code, CameraError::kNotFound);
  EXPECT_NE(src.error().message.find("found"), std::string::npos) << src.error().message;
  EXPECT_NE(src.error().message.find("libcamera"), std::string::npos);
}

TEST(ListDevices, EveryBackendReports) {
  std::vector<std::string> notes;
  list_devices(&notes);
  ASSERT_EQ(notes.size(), 2u);
  EXPECT_EQ(notes[0].rfind("aravis", 0), 0u);
  EXPECT_EQ(notes[1].rfind("libcamera", 0), 0u);
}

}  // namespace
}  // namespace argraph::camera

#include <argraph/camera/synthetic.h>
#if ARGRAPH_HAVE_CALIB
#include <argraph/calib/markers.h>
#endif
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>

namespace argraph::camera {
namespace {

#if ARGRAPH_HAVE_CALIB
// The tracker on the room's own markers (launch/scenes/synthetic_markers.yaml) against the
// true camera poses, over a stretch of the camera's arc: the camera sits within 1 % of its
// distance to the markers and 0.5 degrees (with cornerSubPix refinement it was 1.3-5 % and
// up to 1.7 degrees: its corners fell back to integer pixels).
TEST(Synthetic, MarkerTrackerFindsTheTrueCameraPoseInTheRoom) {
  auto src = open_source("synthetic:room");
  ASSERT_TRUE(src) << src.error().message;
  auto markers = calib::load_marker_scene(std::string(ARGRAPH_SOURCE_DIR) + "/launch/scenes/synthetic_markers.yaml");
  ASSERT_TRUE(markers) << markers.error().message;
  auto tracker = calib::MarkerTracker::create(*markers, (*src)->cameras()[0]);
  ASSERT_TRUE(tracker) << tracker.error().message;
  double worst_pct = 0, worst_deg = 0;
  for (int frame = 0; frame < 12; ++frame) {
    cv::Mat left;
    scene::Pose T_wc = scene::Pose::Identity();
    auto r = (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const FrameView> v) {
      left = cv::Mat(v[0].height_px, v[0].width_px, CV_8UC3, const_cast<std::uint8_t*>(v[0].data),
                     v[0].step_bytes).clone();
      const auto& p = v[0].T_world_camera;
      T_wc.linear() = Eigen::Quaterniond(p[6], p[3], p[4], p[5]).toRotationMatrix();
      T_wc.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
    });
    ASSERT_TRUE(r) << r.error().message;
    auto est = tracker->estimate(left);
    ASSERT_TRUE(est) << "frame " << frame << ": " << est.error().message;
    const scene::Pose T_wc_est = est->T_camera_world.inverse();
    const double distance = (T_wc.translation() - Eigen::Vector3d(0, 1.0, 0.76)).norm();
    const double pct = 100 * (T_wc_est.translation() - T_wc.translation()).norm() / distance;
    const double deg = Eigen::AngleAxisd(T_wc_est.rotation().transpose() * T_wc.rotation()).angle() * 180 / M_PI;
    worst_pct = std::max(worst_pct, pct);
    worst_deg = std::max(worst_deg, deg);
    EXPECT_LT(pct, 1.0) << "frame " << frame << " rms " << est->rms_px << " px";
    EXPECT_LT(deg, 0.5) << "frame " << frame;
  }
  std::printf("tracker on synthetic:room, 12 frames: worst position error %.3f %% of the distance, "
              "worst rotation %.3f deg\n", worst_pct, worst_deg);
}
#endif

TEST(Synthetic, RoomGivesStereoTrueDepthAndPoses) {
  auto src = open_source("synthetic:room");
  ASSERT_TRUE(src) << src.error().message;
  ASSERT_EQ((*src)->views(), 3);
  ASSERT_EQ((*src)->cameras().size(), 2u);
  cv::Mat left, depth;
  std::array<double, 7> pose{};
  auto r = (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const FrameView> v) {
    ASSERT_EQ(v.size(), 3u);
    EXPECT_EQ(v[0].encoding, "bgr8");
    EXPECT_EQ(v[2].encoding, "32FC1");
    EXPECT_EQ(v[0].stamp_ns, v[2].stamp_ns);
    EXPECT_TRUE(v[0].has_pose);
    left = cv::Mat(v[0].height_px, v[0].width_px, CV_8UC3, const_cast<std::uint8_t*>(v[0].data),
                   v[0].step_bytes).clone();
    depth = cv::Mat(v[2].height_px, v[2].width_px, CV_32FC1, const_cast<std::uint8_t*>(v[2].data),
                    v[2].step_bytes).clone();
    pose = v[0].T_world_camera;
  });
  ASSERT_TRUE(r) << r.error().message;
  // Every pixel sees a surface of the closed room.
  EXPECT_EQ(cv::countNonZero(depth != depth), 0);
  double lo, hi;
  cv::minMaxLoc(depth, &lo, &hi);
  EXPECT_GT(lo, 0.3);
  EXPECT_LT(hi, 10.0);
  // The rendered markers are found where the true pose projects their corners.
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_APRILTAG;
  cv::aruco::detectMarkers(left, cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250),
                           corners, ids, params);
  const SyntheticRoom room = SyntheticRoom::make_default();
  ASSERT_GE(ids.size(), 2u) << "markers not visible in the synthetic view";
  Eigen::Quaterniond q(pose[6], pose[3], pose[4], pose[5]);
  scene::Pose T_wc = scene::Pose::Identity();
  T_wc.linear() = q.toRotationMatrix();
  T_wc.translation() = Eigen::Vector3d(pose[0], pose[1], pose[2]);
  const scene::Pose T_cw = T_wc.inverse();
  double err_sum = 0;
  int err_n = 0;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const RoomMarker* m = nullptr;
    for (const auto& mm : room.markers) {
      if (mm.id == ids[k]) m = &mm;
    }
    ASSERT_NE(m, nullptr) << ids[k];
    const auto world = m->corners_m();
    for (int c = 0; c < 4; ++c) {
      const Eigen::Vector3d pc = T_cw * Eigen::Vector3d(world[c][0], world[c][1], world[c][2]);
      const double u = room.left.fx() * pc.x() / pc.z() + room.left.cx();
      const double v = room.left.fy() * pc.y() / pc.z() + room.left.cy();
      // Small markers seen at a grazing angle: AprilTag-style edge refinement puts corners
      // within a pixel or two (cornerSubPix is off by up to 3 px here).
      EXPECT_NEAR(corners[k][c].x, u, 2.0) << "marker " << ids[k] << " corner " << c;
      EXPECT_NEAR(corners[k][c].y, v, 2.0) << "marker " << ids[k] << " corner " << c;
      err_sum += std::hypot(corners[k][c].x - u, corners[k][c].y - v);
      ++err_n;
      // The true depth at the corner pixel is the corner's depth (the table top).
      EXPECT_NEAR(depth.at<float>(int(std::lround(v)), int(std::lround(u))), pc.z(), 0.02);
    }
  }
  EXPECT_LT(err_sum / err_n, 1.0);
}

TEST(Synthetic, UnknownSceneIsNamed) {
  auto src = open_source("synthetic:garden");
  ASSERT_FALSE(src);
  EXPECT_NE(src.error().message.find("synthetic:room"), std::string::npos);
}

}  // namespace
}  // namespace argraph::camera
