#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <argraph/scene/camera_model.h>

namespace argraph::scene {
namespace {

namespace fs = std::filesystem;

class CameraFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("argraph_scene_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const char* name) { return (dir_ / name).string(); }
  void write(const char* name, const std::string& text) { std::ofstream(path(name)) << text; }
  fs::path dir_;
};

CameraModel sample() {
  CameraModel m = CameraModel::pinhole(640, 480, 536.07, 536.02, 342.37, 235.54);
  m.name = "left";
  m.frame_id = "camera_left";
  m.D = {-0.26, -0.04, 0.0018, -0.00028, 0.25};
  m.rms_px = 0.41;
  return m;
}

void expect_same(const CameraModel& a, const CameraModel& b) {
  EXPECT_EQ(a.width_px, b.width_px);
  EXPECT_EQ(a.height_px, b.height_px);
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(a.K[i], b.K[i]) << i;
  ASSERT_EQ(a.D.size(), b.D.size());
  for (std::size_t i = 0; i < a.D.size(); ++i) EXPECT_DOUBLE_EQ(a.D[i], b.D[i]) << i;
}

TEST_F(CameraFiles, ArgraphFormatRoundTrips) {
  ASSERT_TRUE(write_camera_model(path("c.yaml"), sample()));
  auto r = read_camera_model(path("c.yaml"));
  ASSERT_TRUE(r) << r.error().message;
  expect_same(*r, sample());
  EXPECT_EQ(r->name, "left");
  EXPECT_DOUBLE_EQ(r->rms_px, 0.41);
}

TEST_F(CameraFiles, RosCameraInfoRoundTrips) {
  ASSERT_TRUE(write_camera_model(path("c.yaml"), sample(), CameraFileFormat::kRosCameraInfo));
  auto r = read_camera_model(path("c.yaml"));
  ASSERT_TRUE(r) << r.error().message;
  expect_same(*r, sample());
}

TEST_F(CameraFiles, OpenCvFileStorageRoundTrips) {
  ASSERT_TRUE(write_camera_model(path("c.yml"), sample(), CameraFileFormat::kOpenCv));
  auto r = read_camera_model(path("c.yml"));
  ASSERT_TRUE(r) << r.error().message;
  expect_same(*r, sample());
}

TEST_F(CameraFiles, ReadsOpenCvSampleFileWithoutImageSize) {
  write("cam.yml",
        "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ 628.158, 0., 324.099, 0., 628.156, 260.908, 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n"
        "   data: [ 0.0995485, -0.206384, 0.00754589, 0.00336531, 0 ]\n");
  auto r = read_camera_model(path("cam.yml"));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->fx(), 628.158);
  EXPECT_EQ(r->D.size(), 5u);
  EXPECT_EQ(r->width_px, 648);
}

TEST_F(CameraFiles, MissingFieldIsNamed) {
  write("c.yaml", "format: argraph.camera/1\nwidth_px: 640\nheight_px: 480\n");
  auto r = read_camera_model(path("c.yaml"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, CalibError::kMissing);
  EXPECT_NE(r.error().message.find("'K'"), std::string::npos) << r.error().message;
}

TEST_F(CameraFiles, WrongLengthIsReported) {
  write("c.yaml", "format: argraph.camera/1\nwidth_px: 640\nheight_px: 480\nK: [1, 2, 3]\n");
  auto r = read_camera_model(path("c.yaml"));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("expected 9"), std::string::npos) << r.error().message;
}

TEST_F(CameraFiles, NonPositiveFocalLengthIsInvalid) {
  CameraModel m = sample();
  m.K[0] = 0;
  std::string why;
  EXPECT_FALSE(m.IsValid(&why));
  EXPECT_FALSE(write_camera_model(path("c.yaml"), m));
}

TEST_F(CameraFiles, MissingFileIsAnIoError) {
  auto r = read_camera_model(path("nope.yaml"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, CalibError::kIo);
}

TEST_F(CameraFiles, StereoModelRoundTrips) {
  StereoModel s;
  s.left = sample();
  s.right = sample();
  s.right.name = "right";
  s.t_right_left_m = {-0.1, 0.001, 0.002};
  ASSERT_TRUE(write_stereo_model(path("s.yaml"), s));
  auto r = read_stereo_model(path("s.yaml"));
  ASSERT_TRUE(r) << r.error().message;
  expect_same(r->right, s.right);
  EXPECT_NEAR(r->baseline_m(), s.baseline_m(), 1e-12);
}

TEST_F(CameraFiles, MiddleburyCalibToleratesExtraSpaces) {
  write("calib.txt",
        "cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]\n"
        "cam1 = [3979.911  0 1369.115; 0 3979.911 1019.507; 0 0 1]\n"
        "doffs=124.343\nbaseline= 193.001\nwidth=2964\nheight=1988\nndisp=270\nisint=0\n"
        "vmin=23\nvmax=245\ndyavg=0\ndymax=0\n");
  auto r = read_middlebury_calib(path("calib.txt"));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->cam1.cx(), 1369.115);
  EXPECT_DOUBLE_EQ(r->doffs_px, 124.343);
  EXPECT_NEAR(r->baseline_m, 0.193001, 1e-12);
  EXPECT_EQ(r->cam0.width_px, 2964);
  EXPECT_EQ(r->ndisp, 270);
}

TEST_F(CameraFiles, MiddleburyCalibWithoutBaselineIsRejected) {
  write("calib.txt", "cam0=[1 0 1; 0 1 1; 0 0 1]\ncam1=[1 0 1; 0 1 1; 0 0 1]\ndoffs=0\n");
  auto r = read_middlebury_calib(path("calib.txt"));
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("baseline"), std::string::npos);
}

}  // namespace
}  // namespace argraph::scene
