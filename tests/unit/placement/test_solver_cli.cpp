// Runs the placement_solver executable (offline mode) on an analytic floor written as PFM.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <sys/wait.h>

#include <fstream>

#include <argraph/placement/mesh.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>

#include "scenes.h"

namespace argraph::placement {
namespace {

using namespace testing;

struct CliRun {
  int exit_code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(ARGRAPH_BIN_DIR) + "/placement_solver " + args + " 2>&1";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.out += buf;
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(PlacementSolverCli, DropsABoxOntoAFloorAndPrintsTheRestPoseAsJson) {
  const Pinhole cam = test_camera();
  const double pitch = deg(45);
  const Plane floor = floor_plane(pitch, 1.0);
  const std::string depth = ::testing::TempDir() + "/placement_floor.pfm";
  ASSERT_TRUE(scene::write_pfm(depth, render(cam, floor)));
  // A level 0.2 m cube 0.1 m above the floor point at the image centre.
  const Eigen::Vector3d c = Eigen::Vector3d(0, 0, 1.0 / std::sin(pitch)) + up_camera(pitch) * 0.2;
  const Eigen::Quaterniond q(R_camera_level(pitch));
  char pose[256];
  std::snprintf(pose, sizeof pose, "%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f", c.x(), c.y(), c.z(), q.x(), q.y(), q.z(), q.w());
  for (const char* mode : {"paper", "fast"}) {
    SCOPED_TRACE(mode);
    const CliRun r = run("--depth " + depth + " --camera 1000,1000,499.5,399.5,1000,800 --box 0.2,0.2,0.2 --pose " +
                      pose + " --mode " + mode + " --json");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_NE(r.out.find("\"status\":\"rested\""), std::string::npos) << r.out;
    const auto at = r.out.find("\"pose\":[");
    ASSERT_NE(at, std::string::npos) << r.out;
    double p[7];
    ASSERT_EQ(std::sscanf(r.out.c_str() + at, "\"pose\":[%lf,%lf,%lf,%lf,%lf,%lf,%lf]", &p[0], &p[1], &p[2], &p[3],
                          &p[4], &p[5], &p[6]),
              7);
    // The cube's centre ends 0.1 m above the floor (within a few millimetres: one pixel).
    EXPECT_NEAR(floor.Distance(Eigen::Vector3d(p[0], p[1], p[2])), 0.1, 0.004) << r.out;
    EXPECT_NE(r.out.find("\"contacts\":[["), std::string::npos);
    EXPECT_NE(r.out.find("\"queries\":"), std::string::npos);
    EXPECT_NE(r.out.find("\"ms\":"), std::string::npos);
  }
}

TEST(PlacementSolverCli, ModelFileWithCalibrationFileAndHullPointsRestsInFastMode) {
  const Pinhole cam = test_camera();
  const double pitch = deg(45);
  const Plane floor = floor_plane(pitch, 1.0);
  const std::string dir = ::testing::TempDir();
  const std::string depth = dir + "/placement_floor_model.pfm", calib = dir + "/placement_camera.yaml",
                    obj = dir + "/placement_box.obj";
  ASSERT_TRUE(scene::write_pfm(depth, render(cam, floor)));
  ASSERT_TRUE(scene::write_camera_model(
      calib, scene::CameraModel::pinhole(cam.width_px, cam.height_px, cam.fx, cam.fy, cam.cx, cam.cy)));
  {
    const Mesh box = make_box_mesh(Eigen::Vector3d(0.2, 0.2, 0.2), 4);  // 98 vertices, 8 on the hull
    std::ofstream out(obj);
    for (const auto& v : box.vertices_m) out << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : box.triangles) out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
  const Eigen::Vector3d c = Eigen::Vector3d(0, 0, 1.0 / std::sin(pitch)) + up_camera(pitch) * 0.2;
  const Eigen::Quaterniond q(R_camera_level(pitch));
  char pose[256];
  std::snprintf(pose, sizeof pose, "%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f", c.x(), c.y(), c.z(), q.x(), q.y(), q.z(), q.w());
  const CliRun r = run("--depth " + depth + " --calibration " + calib + " --model " + obj + " --points hull --mode fast" +
                       " --pose " + pose + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("\"status\":\"rested\""), std::string::npos) << r.out;
  double p[3];
  const auto at = r.out.find("\"pose\":[");
  ASSERT_NE(at, std::string::npos) << r.out;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at, "\"pose\":[%lf,%lf,%lf", &p[0], &p[1], &p[2]), 3);
  EXPECT_NEAR(floor.Distance(Eigen::Vector3d(p[0], p[1], p[2])), 0.1, 0.004) << r.out;
}

TEST(PlacementSolverCli, MissingDepthFileIsABadInputNamingTheFile) {
  const CliRun r = run("--depth /nonexistent/z.pfm --camera 100,100,50,50,100,100 --box 1,1,1 --pose 0,0,1,0,0,0,1 --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("/nonexistent/z.pfm"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace argraph::placement
