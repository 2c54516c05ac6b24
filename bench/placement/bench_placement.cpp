// bench_placement: per placement, wall time (median of repeats) and collision queries of the
// paper's one-pixel stepping versus the fast hierarchical search, for an 8-point bounding box
// and a 10k-vertex mesh, dropped 100 and 300 px (screen gravity) onto a floor seen by a
// camera pitched 45 degrees down (1000 x 800 px, f = 1000 px, 1 m above the floor), and onto a
// plane tilted 20 degrees.
// Prints one JSON object per line; the fast lines also carry the pose difference to paper.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <argraph/placement/mesh.h>
#include <argraph/placement/placement.h>

using namespace argraph::placement;
using Eigen::Vector2d;
using Eigen::Vector3d;
using argraph::scene::Pose;

namespace {

Pinhole camera() {
  Pinhole c;
  c.fx = c.fy = 1000;
  c.cx = 499.5;
  c.cy = 399.5;
  c.width_px = 1000;
  c.height_px = 800;
  return c;
}

constexpr double kPitch = 0.7853981633974483;
const Vector3d kUp(0, -std::cos(kPitch), -std::sin(kPitch));
constexpr double kHeight = 1.0;

// Depth of the plane {n . X = d} along the ray of pixel (u, v); NaN where it is not seen.
double plane_depth(const Pinhole& c, const Vector3d& n, double d, double u, double v) {
  const Vector3d r((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1);
  const double den = n.dot(r);
  const double z = std::abs(den) > 1e-12 ? d / den : -1;
  return z > 0 ? z : std::numeric_limits<double>::quiet_NaN();
}
double floor_depth(const Pinhole& c, double u, double v) { return plane_depth(c, kUp, -kHeight, u, v); }

}  // namespace

int main() {
  const Pinhole cam = camera();
  const Vector3d size(0.3, 0.2, 0.3);
  struct Object {
    const char* name;
    std::vector<Vector3d> points;
  };
  std::vector<Object> objects;
  objects.push_back({"bbox", *tested_points(make_box_mesh(size), TestedPoints::kBoundingBox)});
  objects.push_back({"all", *tested_points(make_box_mesh(size, 41), TestedPoints::kAllVertices)});

  // The rest pose on the floor: a level box standing on the floor point seen at (499.5, 640).
  const Vector3d F = cam.back_project(499.5, 640, floor_depth(cam, 499.5, 640));
  Pose rest = Pose::Identity();
  rest.linear() = Eigen::AngleAxisd(kPitch, Vector3d::UnitX()).toRotationMatrix();
  rest.translation() = F + kUp * (size.y() / 2 + 1e-4);
  const Vector3d fwd = rest.linear() * Vector3d::UnitZ();

  // Surfaces: the floor, and a plane through F tilted 20 degrees about the forward axis (the
  // box then also rotates onto it: first contact, contact edge, third contact).
  for (const char* surface : {"floor", "tilt20"}) {
    const bool tilted = surface[0] == 't';
    const Vector3d n = tilted ? Vector3d(Eigen::AngleAxisd(20 * 3.14159265358979323846 / 180, fwd) * kUp) : kUp;
    const double d = n.dot(F);
    cv::Mat depth(cam.height_px, cam.width_px, CV_32FC1);
    for (int v = 0; v < cam.height_px; ++v) {
      for (int u = 0; u < cam.width_px; ++u) depth.at<float>(v, u) = static_cast<float>(plane_depth(cam, n, d, u, v));
    }
    auto collider = DepthCollider::create(depth, cam);
    if (!collider) {
      std::fprintf(stderr, "%s\n", collider.error().message.c_str());
      return 1;
    }
    for (const Object& obj : objects) {
      double z_near = 1e9;
      for (const Vector3d& p : obj.points) z_near = std::min(z_near, (rest * p).z());
      for (int drop_px : {100, 300}) {
        Pose start = rest;
        // drop_px one-pixel steps of the nearest vertex above the floor rest pose (on the tilted
        // plane the box also clears the raised side: start 60 px higher).
        start.translation().y() -= (drop_px + (tilted ? 60 : 0)) * z_near / cam.fy;
        PlacementSummary paper_result;
        for (PlacementMode mode : {PlacementMode::kPaper, PlacementMode::kFast}) {
          PlacementOptions o;
          o.mode = mode;
          const int repeats = obj.points.size() > 100 ? (mode == PlacementMode::kPaper ? 3 : 9) : 51;
          std::vector<double> ms;
          PlacementSummary s;
          for (int r = 0; r < repeats; ++r) {
            auto res = drop_on_depth(*collider, obj.points, start, o);
            if (!res) {
              std::fprintf(stderr, "%s\n", res.error().message.c_str());
              return 1;
            }
            s = *res;
            ms.push_back(s.ms);
          }
          std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
          const bool paper = mode == PlacementMode::kPaper;
          std::printf(
              "{\"bench\":\"placement\",\"mode\":\"%s\",\"surface\":\"%s\",\"points\":%zu,\"drop_px\":%d,"
              "\"ms\":%.4f,\"queries\":%llu,\"point_queries\":%llu,\"region_queries\":%llu,\"tile_reads\":%llu,\"steps\":%d,"
              "\"rotation_steps\":%d,\"status\":\"%s\",\"contacts\":%zu",
              paper ? "paper" : "fast", surface, obj.points.size(), drop_px, ms[ms.size() / 2],
              static_cast<unsigned long long>(s.queries()), static_cast<unsigned long long>(s.point_queries),
              static_cast<unsigned long long>(s.region_queries),
              static_cast<unsigned long long>(s.region_tile_reads), s.steps(), s.rotation_steps, to_string(s.status),
              s.contacts_camera_m.size());
          if (paper) {
            paper_result = s;
          } else {
            Vector2d a, b;
            cam.project(paper_result.T_camera_object.translation(), &a);
            cam.project(s.T_camera_object.translation(), &b);
            const double rot_deg =
                Eigen::AngleAxisd(paper_result.T_camera_object.linear().transpose() * s.T_camera_object.linear())
                    .angle() * 180.0 / 3.14159265358979323846;
            std::printf(
              ",\"pose_diff_px\":%.4f,\"rot_diff_deg\":%.4f,\"query_ratio\":%.1f,\"lookup_ratio\":%.1f",
              (a - b).norm(), rot_deg, double(paper_result.queries()) / double(std::max<std::uint64_t>(1, s.queries())),
              double(paper_result.point_queries) /
                  double(std::max<std::uint64_t>(1, s.point_queries + s.region_tile_reads)));
          }
          std::printf("}\n");
          std::fflush(stdout);
        }
      }
    }
  }
  return 0;
}
