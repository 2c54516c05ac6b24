// The offline mode of nodes/stereo_depth, run as a process.
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>

#include "../../support/run_binary.h"
#include "synthetic.h"

namespace argraph::stereo {
namespace {

using test_support::slurp;

class StereoDepthCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/stereo_depth_cli_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    ASSERT_EQ(std::system(("mkdir -p '" + dir_ + "'").c_str()), 0);
    const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
    ASSERT_TRUE(cv::imwrite(path("left.png"), p.left));
    ASSERT_TRUE(cv::imwrite(path("right.png"), p.right));
    std::ofstream(path("calib.txt"))
        << "cam0=[500 0 160; 0 500 120; 0 0 1]\ncam1=[500 0 160; 0 500 120; 0 0 1]\n"
           "doffs=0\nbaseline=100\nwidth=320\nheight=240\nndisp=32\n";
  }
  void TearDown() override { (void)std::system(("rm -rf '" + dir_ + "'").c_str()); }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }

  // Runs stereo_depth with `args`; returns its exit code, stdout in out_, stderr in err_.
  int run(const std::string& args) {
    return test_support::run_binary("stereo_depth", args, path(""), &out_, &err_);
  }
  std::string pair() const {
    return "--left '" + path("left.png") + "' --right '" + path("right.png") + "'";
  }

  std::string dir_, out_, err_;
};

TEST_F(StereoDepthCli, MiddleburyCalibWritesDisparityDepthAndMesh) {
  ASSERT_EQ(run(pair() + " --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                path("d.pfm") + "' --depth-out '" + path("z.pfm") + "' --mesh-out '" +
                path("m.ply") + "' --confidence-out '" + path("c.pfm") + "' --json"),
            0)
      << err_;
  EXPECT_NE(out_.find("\"status\":\"ok\""), std::string::npos) << out_;
  auto d = scene::read_pfm(path("d.pfm"));
  ASSERT_TRUE(d) << d.error().message;
  ASSERT_EQ(d->size(), cv::Size(320, 240));
  EXPECT_NEAR(d->at<float>(115, 170), 18.0, 1.0);  // top-down rows after read_pfm
  EXPECT_NEAR(d->at<float>(20, 280), 6.0, 1.0);
  auto z = scene::read_pfm(path("z.pfm"));
  ASSERT_TRUE(z);
  EXPECT_NEAR(z->at<float>(115, 170), 500 * 0.1 / 18, 0.1);
  EXPECT_EQ(slurp(path("m.ply")).rfind("ply\n", 0), 0u);
  auto c = scene::read_pfm(path("c.pfm"));
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->at<float>(20, 280), 1.0f);  // matched background
  EXPECT_LT(c->at<float>(120, 5), 0.5f);         // left border: filled
}

TEST_F(StereoDepthCli, StereoCalibrationFileRectifiesAndWrites) {
  scene::StereoModel m;
  m.left = scene::CameraModel::pinhole(320, 240, 500, 500, 160, 120);
  m.right = m.left;
  m.t_right_left_m = {-0.1, 0, 0};
  ASSERT_TRUE(scene::write_stereo_model(path("stereo.yaml"), m));
  ASSERT_EQ(run(pair() + " --calibration '" + path("stereo.yaml") + "' --num-disparities 32" +
                " --disparity-out '" + path("d.pfm") + "'"),
            0)
      << err_;
  auto d = scene::read_pfm(path("d.pfm"));
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->at<float>(115, 170), 18.0, 1.0);
}

TEST_F(StereoDepthCli, MissingCalibrationIsAUsageError) {
  EXPECT_EQ(run(pair() + " --disparity-out '" + path("d.pfm") + "'"), 2);
  EXPECT_NE(err_.find("missing calibration"), std::string::npos) << err_;
}

TEST_F(StereoDepthCli, UnreadableCalibrationIsAnError) {
  EXPECT_EQ(run(pair() + " --middlebury-calib '" + path("nope.txt") + "' --disparity-out '" +
                path("d.pfm") + "' --json"),
            1);
  EXPECT_NE(err_.find("nope.txt"), std::string::npos) << err_;
  EXPECT_NE(out_.find("\"status\":\"error\""), std::string::npos) << out_;
}

TEST_F(StereoDepthCli, MismatchedSizesAreAnErrorNamingBothFiles) {
  cv::Mat small = cv::imread(path("right.png"))(cv::Rect(0, 0, 300, 240)).clone();
  ASSERT_TRUE(cv::imwrite(path("small.png"), small));
  EXPECT_EQ(run("--left '" + path("left.png") + "' --right '" + path("small.png") +
                "' --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                path("d.pfm") + "'"),
            1);
  EXPECT_NE(err_.find("300x240"), std::string::npos) << err_;
  EXPECT_NE(err_.find("small.png"), std::string::npos) << err_;
}

TEST_F(StereoDepthCli, ImageOfAnotherSizeThanTheCalibrationIsAnError) {
  std::ofstream(path("calib640.txt"))
      << "cam0=[500 0 320; 0 500 240; 0 0 1]\ncam1=[500 0 320; 0 500 240; 0 0 1]\n"
         "doffs=0\nbaseline=100\nwidth=640\nheight=480\nndisp=32\n";
  EXPECT_EQ(run(pair() + " --middlebury-calib '" + path("calib640.txt") + "' --disparity-out '" +
                path("d.pfm") + "'"),
            1);
  EXPECT_NE(err_.find("640x480"), std::string::npos) << err_;
}

TEST_F(StereoDepthCli, BlackImagesGiveAnAllUnknownMapFlaggedAsSuch) {
  const cv::Mat black = cv::Mat::zeros(240, 320, CV_8UC3);
  ASSERT_TRUE(cv::imwrite(path("black.png"), black));
  EXPECT_EQ(run("--left '" + path("black.png") + "' --right '" + path("black.png") +
                "' --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                path("d.pfm") + "' --depth-out '" + path("z.pfm") + "' --json"),
            3);
  EXPECT_NE(out_.find("\"status\":\"all_unknown\""), std::string::npos) << out_;
  auto d = scene::read_pfm(path("d.pfm"));
  ASSERT_TRUE(d);
  EXPECT_TRUE(std::isinf(d->at<float>(100, 100)));
  EXPECT_EQ(cv::countNonZero((*d == *d) & (*d < 1e30f)), 0);  // every pixel unknown (inf)
}

TEST_F(StereoDepthCli, MissingImageFileIsAnError) {
  EXPECT_EQ(run("--left '" + path("none.png") + "' --right '" + path("right.png") +
                "' --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                path("d.pfm") + "'"),
            1);
  EXPECT_NE(err_.find("none.png"), std::string::npos) << err_;
}

TEST_F(StereoDepthCli, EachMatcherWritesTheLayeredDisparity) {
  for (const std::string matcher : {"sgbm", "census"}) {
    ASSERT_EQ(run(pair() + " --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                  path("d.pfm") + "' --matcher " + matcher + " --json"),
              0)
        << matcher << ": " << err_;
    EXPECT_NE(out_.find("\"matcher\":\"" + matcher + "\""), std::string::npos) << out_;
    auto d = scene::read_pfm(path("d.pfm"));
    ASSERT_TRUE(d) << d.error().message;
    EXPECT_NEAR(d->at<float>(115, 170), 18.0, 1.0) << matcher;
    EXPECT_NEAR(d->at<float>(20, 280), 6.0, 1.0) << matcher;
  }
}

TEST_F(StereoDepthCli, UnknownMatcherIsAUsageErrorNamingIt) {
  EXPECT_EQ(run(pair() + " --middlebury-calib '" + path("calib.txt") + "' --disparity-out '" +
                path("d.pfm") + "' --matcher bm"),
            2);
  EXPECT_NE(err_.find("'bm'"), std::string::npos) << err_;
  EXPECT_NE(err_.find("census"), std::string::npos) << err_;
}

// Bus mode: the parameter is checked against its choices before the node joins a graph.
TEST_F(StereoDepthCli, BusModeRefusesAnUnknownMatcherParam) {
  const int rc = run("--param matcher=bm");
  // A build without libs/node (nodes/stereo_depth/CMakeLists.txt) has no bus mode and says so.
  if (rc == 2 && err_.find("built without libs/node") != std::string::npos)
    GTEST_SKIP() << "this stereo_depth has no bus mode: " << err_;
  EXPECT_EQ(rc, 2);
  EXPECT_NE((out_ + err_).find("matcher"), std::string::npos) << out_ << err_;
  EXPECT_NE((out_ + err_).find("sgbm|census"), std::string::npos) << out_ << err_;
}

TEST_F(StereoDepthCli, UnknownFlagIsAUsageError) {
  EXPECT_EQ(run(pair() + " --frobnicate 3"), 2);
  EXPECT_NE(err_.find("--frobnicate"), std::string::npos) << err_;
}

}  // namespace
}  // namespace argraph::stereo
