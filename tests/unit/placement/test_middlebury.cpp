// Real data: a box dropped onto the seat of the Middlebury 2014 Motorcycle, with depth from
// the ground-truth disparity that python3-skimage ships (motorcycle_disp.npz).
//
// skimage's copy is the full 2964 x 2000 scene downscaled by 4 (741 x 500, disparities up to
// 60 instead of 240), so the calibration is scaled by 1/4: f = 3979.911 / 4, doffs =
// 124.343 / 4, principal point (c + 0.5) / 4 - 0.5 (pixel centres), baseline unchanged
// (193.001 mm). Z = f B / (d + doffs) is then the same as at full resolution.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>

#include <zlib.h>

#include <argraph/placement/mesh.h>
#include <argraph/placement/placement.h>

namespace argraph::placement {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using scene::Pose;

constexpr const char* kDisp = "/usr/lib/python3/dist-packages/skimage/data/motorcycle_disp.npz";

std::uint32_t u32(const std::string& b, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}
std::uint16_t u16(const std::string& b, std::size_t at) {
  std::uint16_t v;
  std::memcpy(&v, b.data() + at, 2);
  return v;
}

// Reads the single float32 array of an .npz (zip, deflate) into a rows x cols CV_32FC1.
bool read_npz_f32(const std::string& path, cv::Mat* out, std::string* why) {
  std::ifstream f(path, std::ios::binary);
  const std::string zip((std::istreambuf_iterator<char>(f)), {});
  const std::size_t eocd = zip.rfind(std::string("PK\x05\x06", 4));
  if (eocd == std::string::npos) return *why = "no zip end record", false;
  const std::size_t cd = u32(zip, eocd + 16);
  if (u32(zip, cd) != 0x02014b50) return *why = "no central directory", false;
  const std::uint16_t method = u16(zip, cd + 10);
  const std::uint32_t csize = u32(zip, cd + 20), usize = u32(zip, cd + 24);
  const std::size_t local = u32(zip, cd + 42);
  const std::size_t data = local + 30 + u16(zip, local + 26) + u16(zip, local + 28);
  std::string npy(usize, '\0');
  if (method == 0) {
    npy = zip.substr(data, usize);
  } else {
    z_stream zs{};
    inflateInit2(&zs, -15);
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(zip.data() + data));
    zs.avail_in = csize;
    zs.next_out = reinterpret_cast<Bytef*>(npy.data());
    zs.avail_out = usize;
    const int rc = inflate(&zs, Z_FINISH);
    inflateEnd(&zs);
    if (rc != Z_STREAM_END) return *why = "inflate failed", false;
  }
  if (npy.compare(0, 6, "\x93NUMPY") != 0) return *why = "not .npy", false;
  const std::size_t hlen = u16(npy, 8);
  const std::string header = npy.substr(10, hlen);
  if (header.find("'<f4'") == std::string::npos) return *why = "not float32: " + header, false;
  int rows = 0, cols = 0;
  const std::size_t s = header.find("'shape': (");
  if (s == std::string::npos || std::sscanf(header.c_str() + s, "'shape': (%d, %d)", &rows, &cols) != 2) {
    return *why = "no shape: " + header, false;
  }
  if (npy.size() < 10 + hlen + std::size_t(rows) * cols * 4) return *why = "truncated", false;
  *out = cv::Mat(rows, cols, CV_32FC1);
  std::memcpy(out->data, npy.data() + 10 + hlen, std::size_t(rows) * cols * 4);
  return true;
}

TEST(Middlebury, BoxDroppedOnTheMotorcycleSeatRestsOnTheGroundTruthSurface) {
  cv::Mat disp;
  std::string why;
  ASSERT_TRUE(read_npz_f32(kDisp, &disp, &why)) << kDisp << ": " << why;
  ASSERT_EQ(disp.cols, 741);
  ASSERT_EQ(disp.rows, 500);
  const double s = 0.25, f = 3979.911 * s, doffs = 124.343 * s, B = 0.193001;
  Pinhole cam{f, f, (1244.772 + 0.5) * s - 0.5, (1019.507 + 0.5) * s - 0.5, disp.cols, disp.rows};
  cv::Mat depth(disp.size(), CV_32FC1);
  for (int v = 0; v < disp.rows; ++v) {
    for (int u = 0; u < disp.cols; ++u) {
      const float d = disp.at<float>(v, u);
      depth.at<float>(v, u) = std::isfinite(d) ? static_cast<float>(f * B / (d + doffs)) : NAN;
    }
  }
  auto collider = DepthCollider::create(depth, cam);
  ASSERT_TRUE(collider) << collider.error().message;
  // The seat top around pixel (230, 185); start an 8 cm cube at the seat's depth, 50 px higher.
  std::vector<float> seat;
  for (int v = 180; v <= 190; ++v) {
    for (int u = 220; u <= 240; ++u) {
      if (std::isfinite(depth.at<float>(v, u))) seat.push_back(depth.at<float>(v, u));
    }
  }
  ASSERT_GT(seat.size(), 50u);
  std::nth_element(seat.begin(), seat.begin() + seat.size() / 2, seat.end());
  const double z_seat = seat[seat.size() / 2];
  Pose T0 = Pose::Identity();
  T0.translation() = cam.back_project(230, 130, z_seat);
  const auto points = *tested_points(make_box_mesh(Vector3d(0.08, 0.08, 0.08)), TestedPoints::kBoundingBox);
  std::vector<Pose> rest;
  for (PlacementMode mode : {PlacementMode::kPaper, PlacementMode::kFast}) {
    SCOPED_TRACE(mode == PlacementMode::kPaper ? "paper" : "fast");
    PlacementOptions o;
    o.mode = mode;
    auto r = drop_on_depth(*collider, points, T0, o);
    ASSERT_TRUE(r);
    rest.push_back(r->T_camera_object);
    EXPECT_EQ(r->status, PlacementStatus::kRested) << r->message;
    ASSERT_GE(r->contacts_camera_m.size(), 1u);
    for (const Vector3d& c : r->contacts_camera_m) {
      Vector2d uv;
      ASSERT_TRUE(cam.project(c, &uv));
      // The surface near the contact: a least-squares plane z = a u + b v + e through the
      // ground-truth depth of a 7 x 7 window (pixels of the same surface: within 5 cm).
      const int cu = static_cast<int>(std::lround(uv.x())), cv_ = static_cast<int>(std::lround(uv.y()));
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
      int n = 0;
      for (int v = cv_ - 3; v <= cv_ + 3; ++v) {
        for (int u = cu - 3; u <= cu + 3; ++u) {
          if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
          const float z = depth.at<float>(v, u);
          if (!std::isfinite(z) || std::abs(z - c.z()) > 0.05) continue;
          const Vector3d x(u, v, 1);
          A += x * x.transpose();
          rhs += x * z;
          ++n;
        }
      }
      ASSERT_GE(n, 12) << "too few ground-truth pixels near contact " << uv.transpose();
      const Vector3d abc = A.ldlt().solve(rhs);
      const double z_fit = abc.dot(Vector3d(uv.x(), uv.y(), 1));
      const double pw = std::abs(abc.x()) + std::abs(abc.y());  // one pixel's worth of depth
      const double gap = z_fit - c.z();
      std::printf("contact px (%.1f, %.1f) z %.4f m: fitted %.4f m, gap %.2f mm, pixel's worth %.2f mm\n", uv.x(),
                  uv.y(), c.z(), z_fit, gap * 1e3, pw * 1e3);
      EXPECT_GT(gap, -(0.5 * pw + 1e-3)) << "contact below the fitted surface";
      EXPECT_LT(gap, 1.5 * pw + 1e-3) << "contact floats above the fitted surface";
    }
  }
  // Fast mode rests where paper mode does (within 1 px and 0.5 degrees).
  Vector2d a, b;
  cam.project(rest[0].translation(), &a);
  cam.project(rest[1].translation(), &b);
  EXPECT_LE((a - b).norm(), 1.0);
  EXPECT_LE(Eigen::AngleAxisd(rest[0].linear().transpose() * rest[1].linear()).angle() * 180 / M_PI, 0.5);
}

}  // namespace
}  // namespace argraph::placement
