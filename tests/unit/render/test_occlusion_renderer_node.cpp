// occlusion_renderer --image ... run as a process on files written by the test.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>

namespace {

namespace fs = std::filesystem;

struct ProcessResult {
  int rc = -1;
  std::string output;
};

ProcessResult run_node(const std::string& args) {
  const std::string cmd = std::string(ARGRAPH_BIN_DIR) + "/occlusion_renderer " + args + " 2>&1";
  ProcessResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[512];
  while (size_t n = fread(buf, 1, sizeof buf, p)) r.output.append(buf, n);
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// A 160x120 camera looking at a wall (2 m) with a 0.6 m square face at 1 m in the middle.
class OfflineNode : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("argraph_node_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    cam_ = argraph::scene::CameraModel::pinhole(160, 120, 150, 150, 79.5, 59.5);
    cam_.name = "test";
    ASSERT_TRUE(argraph::scene::write_camera_model(path("cam.yaml"), cam_));
    cv::Mat image(120, 160, CV_8UC3, cv::Scalar(40, 90, 140));
    ASSERT_TRUE(cv::imwrite(path("image.png"), image));
    depth_ = cv::Mat(120, 160, CV_32FC1);
    for (int v = 0; v < 120; ++v)
      for (int u = 0; u < 160; ++u) {
        const double x = (u - 79.5) / 150, y = (v - 59.5) / 150;
        depth_.at<float>(v, u) = (std::abs(x) <= 0.3 && std::abs(y) <= 0.3) ? 1.0f : 2.0f;
      }
    ASSERT_TRUE(argraph::scene::write_pfm(path("depth.pfm"), depth_));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // A cube behind the 1 m face, partly in front of the wall on the right.
  static constexpr const char* kObject = "--object box:0.4,0.4,0.4:0.3,0,1.5,0,0,0,1:1,0,0";
  fs::path dir_;
  argraph::scene::CameraModel cam_;
  cv::Mat depth_;
};

TEST_F(OfflineNode, ZBufferModeWritesCompositeKeyAndMask) {
  const ProcessResult r = run_node("--image " + path("image.png") + " --depth " + path("depth.pfm") + " --calibration " +
                    path("cam.yaml") + " " + kObject + " --mode zbuffer --out " + path("c.png") +
                    " --key-out " + path("k.png") + " --mask-out " + path("m.png"));
  ASSERT_EQ(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find("EGL"), std::string::npos) << "the context choice is logged";
  const cv::Mat c = cv::imread(path("c.png")), k = cv::imread(path("k.png")),
                m = cv::imread(path("m.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(c.empty() || k.empty() || m.empty());
  // Cube spans x 0.1..0.5 at z 1.3..1.7: hidden behind the face (u < 79.5 + 45), visible right of it.
  EXPECT_EQ(m.at<uchar>(60, 118), 0);
  EXPECT_EQ(c.at<cv::Vec3b>(60, 118), cv::Vec3b(40, 90, 140));
  EXPECT_EQ(m.at<uchar>(60, 135), 255);
  EXPECT_GT(k.at<cv::Vec3b>(60, 135)[2], 100);
  EXPECT_EQ(k.at<cv::Vec3b>(60, 118), cv::Vec3b(0, 0, 0));
}

TEST_F(OfflineNode, DisparityWithMiddleburyCalibGivesTheSameMaskAsDepth) {
  // f B / (d + doffs) = Z with f = 150, B = 0.2 m, doffs = 3.
  cv::Mat disp = 150.0 * 0.2 / depth_ - 3.0;
  disp.at<float>(0, 0) = std::numeric_limits<float>::infinity();  // unknown
  ASSERT_TRUE(argraph::scene::write_pfm(path("disp.pfm"), disp));
  std::ofstream(path("calib.txt")) << "cam0=[150 0 79.5; 0 150 59.5; 0 0 1]\n"
                                      "cam1=[150 0 82.5; 0 150 59.5; 0 0 1]\n"
                                      "doffs=3\nbaseline=200\nwidth=160\nheight=120\nndisp=64\n";
  const ProcessResult a = run_node("--image " + path("image.png") + " --disparity " + path("disp.pfm") +
                    " --middlebury-calib " + path("calib.txt") + " --calibration " + path("cam.yaml") + " " +
                    kObject + " --mode zbuffer --out " + path("c1.png") + " --mask-out " + path("m1.png"));
  ASSERT_EQ(a.rc, 0) << a.output;
  const ProcessResult b = run_node("--image " + path("image.png") + " --depth " + path("depth.pfm") + " --calibration " +
                    path("cam.yaml") + " " + kObject + " --mode zbuffer --out " + path("c2.png") +
                    " --mask-out " + path("m2.png"));
  ASSERT_EQ(b.rc, 0) << b.output;
  const cv::Mat m1 = cv::imread(path("m1.png"), cv::IMREAD_GRAYSCALE), m2 = cv::imread(path("m2.png"), cv::IMREAD_GRAYSCALE);
  EXPECT_LE(cv::countNonZero(m1 != m2), 2);
}

TEST_F(OfflineNode, ModelModeWithPhantomsMatchesZBuffer) {
  const std::string phantoms = " --phantom box:20,20,0.01:0,0,2.005,0,0,0,1 --phantom box:0.6,0.6,0.4:0,0,1.2,0,0,0,1";
  const ProcessResult a = run_node("--image " + path("image.png") + " --calibration " + path("cam.yaml") + " " + kObject +
                    phantoms + " --mode model --out " + path("c1.png") + " --mask-out " + path("m1.png"));
  ASSERT_EQ(a.rc, 0) << a.output;
  const ProcessResult b = run_node("--image " + path("image.png") + " --depth " + path("depth.pfm") + " --calibration " +
                    path("cam.yaml") + " " + kObject + " --mode zbuffer --out " + path("c2.png") +
                    " --mask-out " + path("m2.png"));
  ASSERT_EQ(b.rc, 0) << b.output;
  const cv::Mat m1 = cv::imread(path("m1.png"), cv::IMREAD_GRAYSCALE), m2 = cv::imread(path("m2.png"), cv::IMREAD_GRAYSCALE);
  EXPECT_LE(cv::countNonZero(m1 != m2), 120);  // 1 px rim of the silhouette at most
  EXPECT_GT(cv::countNonZero(m1), 200);
}

TEST_F(OfflineNode, MeshModeWithADepthMeshFileMatchesZBuffer) {
  // The wall (2 m) and the face (1 m) as two quads in an OBJ, camera frame.
  std::ofstream(path("mesh.obj")) << "v -10 -10 2\nv 10 -10 2\nv 10 10 2\nv -10 10 2\n"
                                     "v -0.3 -0.3 1\nv 0.3 -0.3 1\nv 0.3 0.3 1\nv -0.3 0.3 1\n"
                                     "o wall\nf 1 2 3\nf 1 3 4\no face\nf 5 6 7\nf 5 7 8\n";
  const ProcessResult a = run_node("--image " + path("image.png") + " --calibration " + path("cam.yaml") + " " +
                                   kObject + " --mesh " + path("mesh.obj") + " --mode mesh --out " + path("c1.png") +
                                   " --mask-out " + path("m1.png"));
  ASSERT_EQ(a.rc, 0) << a.output;
  const ProcessResult b = run_node("--image " + path("image.png") + " --depth " + path("depth.pfm") +
                                   " --calibration " + path("cam.yaml") + " " + kObject +
                                   " --mode zbuffer --out " + path("c2.png") + " --mask-out " + path("m2.png"));
  ASSERT_EQ(b.rc, 0) << b.output;
  const cv::Mat m1 = cv::imread(path("m1.png"), cv::IMREAD_GRAYSCALE), m2 = cv::imread(path("m2.png"), cv::IMREAD_GRAYSCALE);
  EXPECT_LE(cv::countNonZero(m1 != m2), 120);
  EXPECT_GT(cv::countNonZero(m1), 200);
}

TEST_F(OfflineNode, MissingImageIsNamedInTheError) {
  const ProcessResult r = run_node("--image " + path("missing.png") + " --calibration " + path("cam.yaml") + " " + kObject +
                    " --out " + path("c.png"));
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.output.find("missing.png"), std::string::npos) << r.output;
}

TEST_F(OfflineNode, UnreadableCalibrationIsNamedInTheError) {
  std::ofstream(path("bad.yaml")) << "::: not yaml [";
  const ProcessResult r = run_node("--image " + path("image.png") + " --calibration " + path("bad.yaml") + " " + kObject +
                    " --out " + path("c.png"));
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.output.find("bad.yaml"), std::string::npos) << r.output;
}

TEST_F(OfflineNode, DepthOfAnotherSizeIsRejected) {
  ASSERT_TRUE(argraph::scene::write_pfm(path("small.pfm"), cv::Mat(10, 20, CV_32FC1, cv::Scalar(1))));
  const ProcessResult r = run_node("--image " + path("image.png") + " --depth " + path("small.pfm") + " --calibration " +
                    path("cam.yaml") + " " + kObject + " --out " + path("c.png"));
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.output.find("20x10"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("160x120"), std::string::npos) << r.output;
}

TEST_F(OfflineNode, ImageOfAnotherSizeIsRejected) {
  ASSERT_TRUE(cv::imwrite(path("big.png"), cv::Mat(130, 170, CV_8UC3, cv::Scalar(0))));
  const ProcessResult r = run_node("--image " + path("big.png") + " --calibration " + path("cam.yaml") + " " + kObject +
                    " --out " + path("c.png"));
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.output.find("170x130"), std::string::npos) << r.output;
}

TEST_F(OfflineNode, BadModeAndBadObjectAreUsageErrors) {
  const std::string base = "--image " + path("image.png") + " --calibration " + path("cam.yaml") + " --out " + path("c.png");
  ProcessResult r = run_node(base + " " + kObject + " --mode sideways");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.output.find("sideways"), std::string::npos) << r.output;
  r = run_node(base + " --object box:0.1,0.1,0.1:1,2");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.output.find("--object"), std::string::npos) << r.output;
  r = run_node(base + " --object " + path("nomodel.obj") + ":0,0,1,0,0,0,1");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.output.find("nomodel.obj"), std::string::npos) << r.output;
}

// A calibration with lens distortion: the image is taken in the camera's own geometry and the
// virtual objects are drawn where cv::projectPoints (with the distortion) puts them.
TEST_F(OfflineNode, DistortedCalibrationDrawsWhereProjectPointsPutsTheObject) {
  auto cam = cam_;
  cam.D = {-0.27, 0.05, 0, 0, 0};
  ASSERT_TRUE(argraph::scene::write_camera_model(path("distorted.yaml"), cam));
  const ProcessResult r = run_node("--image " + path("image.png") + " --calibration " + path("distorted.yaml") +
                                   " --object box:0.04,0.04,0.04:0.4,0.3,1,0,0,0,1 --mode none --out " +
                                   path("c.png") + " --mask-out " + path("m.png"));
  ASSERT_EQ(r.rc, 0) << r.output;
  const cv::Mat m = cv::imread(path("m.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(m.empty());
  const cv::Moments mo = cv::moments(m, true);
  ASSERT_GT(mo.m00, 10);
  const cv::Point2d drawn(mo.m10 / mo.m00, mo.m01 / mo.m00);
  const cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  std::vector<cv::Point2d> with, without;
  const std::vector<cv::Point3d> centre{{0.4, 0.3, 1.0}};
  cv::projectPoints(centre, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cam.D, with);
  cv::projectPoints(centre, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, std::vector<double>(5, 0.0), without);
  EXPECT_LT(cv::norm(drawn - with[0]), 1.0) << "drawn at " << drawn << ", projectPoints " << with[0];
  EXPECT_GT(cv::norm(without[0] - with[0]), 3.0);  // the distortion matters here
}

}  // namespace
