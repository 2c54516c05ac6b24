#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <argraph/scene/pfm.h>
#include <argraph/scene/pose.h>

namespace argraph::scene {
namespace {

TEST(Pose, ParsesAndNormalisesQuaternion) {
  auto p = parse_pose("1, 2,3, 0,0,0,2");
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_TRUE(p->translation().isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE(p->rotation().isApprox(Eigen::Matrix3d::Identity()));
}

TEST(Pose, FormatThenParseIsIdentity) {
  Pose a = Pose::Identity();
  a.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  a.translation() = Eigen::Vector3d(0.1, -0.2, 1.5);
  auto b = parse_pose(format_pose(a));
  ASSERT_TRUE(b);
  EXPECT_TRUE(b->isApprox(a, 1e-12));
}

TEST(Pose, RejectsWrongCountAndJunk) {
  EXPECT_FALSE(parse_pose("1,2,3"));
  EXPECT_FALSE(parse_pose("1,2,3,0,0,0,x"));
  EXPECT_FALSE(parse_pose("1,2,3,0,0,0,0"));
  auto r = parse_pose("1,2");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("expected 7"), std::string::npos);
}

TEST(Pfm, RoundTripKeepsRowsTopDownAndUnknownAsInf) {
  cv::Mat m(3, 4, CV_32FC1);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m.at<float>(r, c) = float(10 * r + c);
  m.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("argraph_pfm_" + std::to_string(::getpid()) + ".pfm")).string();
  ASSERT_TRUE(write_pfm(path, m));
  auto r = read_pfm(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->rows, 3);
  EXPECT_EQ(r->cols, 4);
  EXPECT_EQ(r->at<float>(0, 3), 3.f);
  EXPECT_EQ(r->at<float>(2, 0), 20.f);
  EXPECT_TRUE(std::isinf(r->at<float>(1, 2)));
}

TEST(Pfm, StoredBottomUpOnDisk) {
  cv::Mat m(2, 1, CV_32FC1);
  m.at<float>(0, 0) = 1.f;  // top row
  m.at<float>(1, 0) = 2.f;  // bottom row
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("argraph_pfm2_" + std::to_string(::getpid()) + ".pfm")).string();
  ASSERT_TRUE(write_pfm(path, m));
  std::ifstream in(path, std::ios::binary);
  std::string header((std::istreambuf_iterator<char>(in)), {});
  std::filesystem::remove(path);
  ASSERT_GE(header.size(), 8u);
  float first;
  std::memcpy(&first, header.data() + header.size() - 8, 4);
  EXPECT_EQ(first, 2.f);
}

TEST(Pfm, TruncatedFileIsReported) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("argraph_pfm3_" + std::to_string(::getpid()) + ".pfm")).string();
  std::ofstream(path, std::ios::binary) << "Pf\n4 4\n-1.0\n" << std::string(10, '\0');
  auto r = read_pfm(path);
  std::filesystem::remove(path);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, PfmError::kTruncated);
}

TEST(Pfm, NotAPfmIsAFormatError) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("argraph_pfm4_" + std::to_string(::getpid()) + ".pfm")).string();
  std::ofstream(path) << "P6\n1 1\n255\n";
  auto r = read_pfm(path);
  std::filesystem::remove(path);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, PfmError::kFormat);
}

}  // namespace
}  // namespace argraph::scene

#include <argraph/scene/scene_file.h>

namespace argraph::scene {
namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            (name + std::to_string(::getpid()) + ".yaml")).string();
  std::ofstream(path) << text;
  return path;
}

TEST(SceneFile, ReadsBoxesAndModelsWithRelativePaths) {
  const std::string path = write_temp("scene_ok", R"(format: argraph.scene/1
objects:
  - id: cube
    box: [0.1, 0.2, 0.3]
    pose: [0, 0, 1, 0, 0, 0, 1]
    color: [1, 0, 0, 1]
    drop: true
    placement: fast
  - id: board
    role: real
    model: board.obj
    parent: world
)");
  auto s = read_scene(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->objects.size(), 2u);
  EXPECT_EQ(s->objects[0].model_spec(), "box:0.1,0.2,0.3");
  EXPECT_TRUE(s->objects[0].drop);
  EXPECT_EQ(s->objects[0].placement, "fast");
  EXPECT_TRUE(s->objects[1].real);
  EXPECT_EQ(std::filesystem::path(s->objects[1].model).filename(), "board.obj");
  EXPECT_TRUE(std::filesystem::path(s->objects[1].model).is_absolute());
}

TEST(SceneFile, UnknownKeyIsReportedWithItsLine) {
  const std::string path = write_temp("scene_bad", "format: argraph.scene/1\nobjects:\n"
                                                   "  - id: a\n    box: [1,1,1]\n    colour: [1,1,1,1]\n");
  auto s = read_scene(path);
  std::filesystem::remove(path);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find(":5: unknown key 'colour'"), std::string::npos)
      << s.error().message;
}

TEST(SceneFile, DuplicateIdsAreRejected) {
  const std::string path = write_temp("scene_dup", "format: argraph.scene/1\nobjects:\n"
                                                   "  - {id: a, box: [1,1,1]}\n  - {id: a, box: [1,1,1]}\n");
  auto s = read_scene(path);
  std::filesystem::remove(path);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("duplicate"), std::string::npos);
}

}  // namespace
}  // namespace argraph::scene
