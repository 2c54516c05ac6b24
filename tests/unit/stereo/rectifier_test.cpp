#include <argraph/stereo/rectifier.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/stereo/depth.h>
#include <argraph/stereo/disparity.h>

#include "synthetic.h"

namespace argraph::stereo {
namespace {

constexpr int kW = 320, kH = 240;

scene::CameraModel camera(double k1) {
  scene::CameraModel c = scene::CameraModel::pinhole(kW, kH, 400, 400, 160, 120);
  c.D = {k1, 0, 0, 0, 0};
  return c;
}

scene::StereoModel rig(double k1, cv::Vec3d rvec, cv::Vec3d t) {
  scene::StereoModel m;
  m.left = camera(k1);
  m.right = camera(k1);
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.at<double>(i / 3, i % 3);
  m.t_right_left_m = {t[0], t[1], t[2]};
  return m;
}

// Renders the textured plane z = z_m (left camera frame) as seen by the left (right=false)
// or right camera of `m`, with the cameras' distortion.
cv::Mat render_plane(const scene::StereoModel& m, bool right, double z_m, const cv::Mat& tex,
                     double tex_px_per_m) {
  const scene::CameraModel& c = right ? m.right : m.left;
  std::vector<cv::Point2f> px;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) px.emplace_back(float(x), float(y));
  std::vector<cv::Point2f> n;
  cv::Mat K(3, 3, CV_64F, const_cast<double*>(c.K.data()));
  cv::undistortPoints(px, n, K, cv::Mat(c.D));
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t(0, 0, 0);
  if (right) {
    R = cv::Matx33d(m.R_right_left.data());
    t = cv::Vec3d(m.t_right_left_m.data());
  }
  const cv::Vec3d o = -(R.t() * t);  // camera centre in the left frame
  cv::Mat mapx(kH, kW, CV_32F), mapy(kH, kW, CV_32F);
  for (int i = 0; i < kW * kH; ++i) {
    const cv::Vec3d d = R.t() * cv::Vec3d(n[i].x, n[i].y, 1.0);
    const double s = (z_m - o[2]) / d[2];
    mapx.at<float>(i / kW, i % kW) = float((o[0] + s * d[0]) * tex_px_per_m + tex.cols / 2.0);
    mapy.at<float>(i / kW, i % kW) = float((o[1] + s * d[1]) * tex_px_per_m + tex.rows / 2.0);
  }
  cv::Mat out;
  cv::remap(tex, out, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

TEST(Rectifier, IdealRigRectifiesToTheSameImage) {
  const auto m = rig(0.0, {0, 0, 0}, {-0.1, 0, 0});
  auto r = Rectifier::create(m);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->geometry().focal_px, 400, 1.0);
  EXPECT_NEAR(r->geometry().baseline_m, 0.1, 1e-9);
  EXPECT_DOUBLE_EQ(r->geometry().doffs_px, 0.0);
  const cv::Mat img = testing::texture({kW, kH}, 3);
  cv::Mat l, rr;
  ASSERT_TRUE(r->rectify(img, img, &l, &rr));
  cv::Mat diff;
  cv::absdiff(l(cv::Rect(10, 10, kW - 20, kH - 20)), img(cv::Rect(10, 10, kW - 20, kH - 20)), diff);
  EXPECT_LT(cv::mean(diff)[0], 2.0);
}

TEST(Rectifier, RotatedDistortedRigRecoversPlaneDepth) {
  const auto m = rig(-0.05, {0.01, -0.02, 0.005}, {-0.1, 0.002, 0.001});
  const cv::Mat tex = testing::texture({480, 360}, 9);
  const double z = 1.5;
  const cv::Mat left = render_plane(m, false, z, tex, 300);
  const cv::Mat right = render_plane(m, true, z, tex, 300);
  auto r = Rectifier::create(m);
  ASSERT_TRUE(r) << r.error().message;
  cv::Mat lr, rr;
  ASSERT_TRUE(r->rectify(left, right, &lr, &rr));
  MatcherOptions o;
  o.num_disparities = 48;
  auto matcher = StereoMatcher::create(o);
  ASSERT_TRUE(matcher);
  auto d = matcher->compute(lr, rr);
  ASSERT_TRUE(d) << d.error().message;
  auto depth = disparity_to_depth(d->disparity_px, r->geometry());
  ASSERT_TRUE(depth);
  std::vector<float> c;
  const cv::Mat centre = (*depth)(cv::Rect(120, 80, 80, 80));
  for (int y = 0; y < centre.rows; ++y)
    for (int x = 0; x < centre.cols; ++x) c.push_back(centre.at<float>(y, x));
  std::nth_element(c.begin(), c.begin() + c.size() / 2, c.end());
  EXPECT_NEAR(c[c.size() / 2], z, 0.02 * z);
}

TEST(Rectifier, FromCamerasWithRAndPMatchesTheStereoModel) {
  const auto m = rig(-0.05, {0.01, -0.02, 0.005}, {-0.1, 0.002, 0.001});
  auto a = Rectifier::create(m);
  ASSERT_TRUE(a);
  // The ROS way: each camera carries its rectification R and projection P.
  cv::Mat K(3, 3, CV_64F, const_cast<double*>(m.left.K.data()));
  cv::Mat D(m.left.D), R(3, 3, CV_64F, const_cast<double*>(m.R_right_left.data()));
  cv::Mat T(3, 1, CV_64F, const_cast<double*>(m.t_right_left_m.data()));
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K, D.reshape(1, 1), K, D.reshape(1, 1), cv::Size(kW, kH), R, T, R1, R2, P1, P2,
                    Q, cv::CALIB_ZERO_DISPARITY, 0.0);
  scene::CameraModel l = m.left, r = m.right;
  for (int i = 0; i < 9; ++i)
    l.R[i] = R1.at<double>(i / 3, i % 3), r.R[i] = R2.at<double>(i / 3, i % 3);
  for (int i = 0; i < 12; ++i)
    l.P[i] = P1.at<double>(i / 4, i % 4), r.P[i] = P2.at<double>(i / 4, i % 4);
  auto b = Rectifier::create_from_cameras(l, r);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_NEAR(b->geometry().focal_px, a->geometry().focal_px, 1e-9);
  EXPECT_NEAR(b->geometry().baseline_m, a->geometry().baseline_m, 1e-9);
  EXPECT_NEAR(b->geometry().cx_px, a->geometry().cx_px, 1e-9);
  const cv::Mat img = testing::texture({kW, kH}, 4);
  cv::Mat la, ra, lb, rb;
  ASSERT_TRUE(a->rectify(img, img, &la, &ra));
  ASSERT_TRUE(b->rectify(img, img, &lb, &rb));
  EXPECT_EQ(cv::norm(la, lb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ra, rb, cv::NORM_INF), 0.0);
  // Without a rectified P there is no baseline: a clear error.
  scene::CameraModel no_p = m.right;
  auto c = Rectifier::create_from_cameras(l, no_p);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, StereoError::kMissingCalibration);
}

// A model whose cameras carry a rectification (R, and P with the right Tx) is rectified with
// it, as create_from_cameras takes it, not with stereoRectify's: here alpha = 1's (a wider
// view, another focal length) in a model that Rectifier's alpha = 0 would rectify
// otherwise. A rectification of another pose (1 mrad turned, the baseline doubled, the
// baseline off the x axis) is refused with what differs.
TEST(Rectifier, AModelWhoseCamerasCarryARectificationIsRectifiedWithItOrRefusedWhenStale) {
  scene::StereoModel m = rig(-0.05, {0.01, -0.02, 0.005}, {-0.1, 0.002, 0.001});
  cv::Mat K(3, 3, CV_64F, m.left.K.data()), D(m.left.D);
  cv::Mat R(3, 3, CV_64F, m.R_right_left.data()), T(3, 1, CV_64F, m.t_right_left_m.data());
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K, D.reshape(1, 1), K, D.reshape(1, 1), cv::Size(kW, kH), R, T, R1, R2, P1, P2,
                    Q, cv::CALIB_ZERO_DISPARITY, 1.0);
  for (int i = 0; i < 9; ++i)
    m.left.R[i] = R1.at<double>(i / 3, i % 3), m.right.R[i] = R2.at<double>(i / 3, i % 3);
  for (int i = 0; i < 12; ++i)
    m.left.P[i] = P1.at<double>(i / 4, i % 4), m.right.P[i] = P2.at<double>(i / 4, i % 4);
  auto own = Rectifier::create(m);
  ASSERT_TRUE(own) << own.error().message;
  auto cams = Rectifier::create_from_cameras(m.left, m.right);
  ASSERT_TRUE(cams) << cams.error().message;
  EXPECT_EQ(own->geometry().focal_px, P1.at<double>(0, 0));
  EXPECT_EQ(own->geometry().focal_px, cams->geometry().focal_px);
  EXPECT_EQ(own->geometry().baseline_m, cams->geometry().baseline_m);
  scene::StereoModel bare = m;
  for (scene::CameraModel* c : {&bare.left, &bare.right}) {
    c->R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    c->P = {};
  }
  auto alpha0 = Rectifier::create(bare);
  ASSERT_TRUE(alpha0);
  EXPECT_GT(std::abs(alpha0->geometry().focal_px - own->geometry().focal_px), 1.0)
      << "the cameras' P is used, not the alpha = 0 rectification of the pose";
  const cv::Mat img = testing::texture({kW, kH}, 4);
  cv::Mat la, ra, lb, rb;
  ASSERT_TRUE(own->rectify(img, img, &la, &ra));
  ASSERT_TRUE(cams->rectify(img, img, &lb, &rb));
  EXPECT_EQ(cv::norm(la, lb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ra, rb, cv::NORM_INF), 0.0);

  auto refused = [](const scene::StereoModel& stale, const std::string& what) {
    auto r = Rectifier::create(stale);
    ASSERT_FALSE(r) << what;
    EXPECT_EQ(r.error().code, StereoError::kInvalidInput);
    EXPECT_NE(r.error().message.find("does not belong to R_right_left / t_right_left_m"),
              std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find(what), std::string::npos) << r.error().message;
  };
  scene::StereoModel turned = m;
  cv::Mat dR, R_new;
  cv::Rodrigues(cv::Vec3d(0, 1e-3, 0), dR);
  R_new = dR * R;
  for (int i = 0; i < 9; ++i) turned.R_right_left[i] = R_new.at<double>(i / 3, i % 3);
  refused(turned, "the rectified frames differ by 1 mrad");
  scene::StereoModel longer = m;
  for (double& v : longer.t_right_left_m) v *= 2;
  refused(longer, "the right P's Tx / fx is");
  scene::StereoModel sideways = m;  // the centre moved 5 deg up, |t| and Tx kept
  const cv::Vec3d t_rect = cv::Matx33d(m.right.R.data()) * cv::Vec3d(m.t_right_left_m.data());
  const double a = 5 * CV_PI / 180;
  const cv::Vec3d t_up = cv::Matx33d(m.right.R.data()).t() *
                         cv::Vec3d(t_rect[0], std::abs(t_rect[0]) * std::tan(a), 0);
  for (int i = 0; i < 3; ++i) sideways.t_right_left_m[i] = t_up[i];
  refused(sideways, "the baseline is 5.00 deg off the rectified x axis");
}

// RectifierOptions::interpolation: cameras that carry their rectification with the right
// projection's principal column moved by half a pixel resample the right image exactly
// between pixels. Every mode copies the left image (an identity map) exactly; on the right,
// a half-pixel shift of fine texture is blurred most by bilinear, less by cubic and least by
// Lanczos, each within a pixel value of the texture shifted by cv::warpAffine in the same
// mode.
TEST(Rectifier, InterpolationModesResampleAsAskedAndCopyWholePixelsExactly) {
  scene::CameraModel l = camera(0.0), r = camera(0.0);
  l.R = r.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  l.P = {400, 0, 160, 0, 0, 400, 120, 0, 0, 0, 1, 0};
  r.P = {400, 0, 160.5, -40, 0, 400, 120, 0, 0, 0, 1, 0};  // Tx = -f B, B = 0.1 m
  cv::Mat img(kH, kW, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);  // texture at the highest frequency
  using I = RectifierOptions::Interpolation;
  const std::pair<I, int> modes[] = {{I::kLinear, cv::INTER_LINEAR},
                                     {I::kCubic, cv::INTER_CUBIC},
                                     {I::kLanczos4, cv::INTER_LANCZOS4}};
  const cv::Rect inner(8, 8, kW - 16, kH - 16);
  double previous_contrast = 0;
  for (const auto& [mode, cv_mode] : modes) {
    RectifierOptions o;
    o.interpolation = mode;
    auto rect = Rectifier::create_from_cameras(l, r, o);
    ASSERT_TRUE(rect) << rect.error().message;
    cv::Mat lr, rr;
    ASSERT_TRUE(rect->rectify(img, img, &lr, &rr));
    EXPECT_EQ(cv::norm(lr(inner), img(inner), cv::NORM_INF), 0.0) << int(mode);
    // Rectified right pixel x shows raw pixel x - 0.5 (the principal column moved right).
    cv::Mat expected;
    const cv::Matx23d shift(1, 0, 0.5, 0, 1, 0);
    cv::warpAffine(img, expected, shift, img.size(), cv_mode, cv::BORDER_REFLECT);
    EXPECT_LE(cv::norm(rr(inner), expected(inner), cv::NORM_INF), 1.0) << int(mode);
    cv::Scalar mean, stddev;
    cv::meanStdDev(rr(inner), mean, stddev);
    EXPECT_GT(stddev[0], previous_contrast + 1.0) << int(mode) << ": sharper than the one before";
    previous_contrast = stddev[0];
  }
  RectifierOptions bad;
  bad.interpolation = static_cast<I>(7);
  auto refused = Rectifier::create_from_cameras(l, r, bad);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, StereoError::kInvalidOptions);
  EXPECT_NE(refused.error().message.find("interpolation"), std::string::npos);
}

TEST(Rectifier, MissingCalibrationIsAnError) {
  scene::StereoModel m;  // K all zero
  auto r = Rectifier::create(m);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StereoError::kMissingCalibration);
  auto no_baseline = Rectifier::create(rig(0.0, {0, 0, 0}, {0, 0, 0}));
  ASSERT_FALSE(no_baseline);
  EXPECT_EQ(no_baseline.error().code, StereoError::kMissingCalibration);
}

TEST(Rectifier, VerticalOrSwappedRigIsUnsupported) {
  auto v = Rectifier::create(rig(0.0, {0, 0, 0}, {0, -0.1, 0}));
  ASSERT_FALSE(v);
  EXPECT_EQ(v.error().code, StereoError::kUnsupported);
  auto s = Rectifier::create(rig(0.0, {0, 0, 0}, {0.1, 0, 0}));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, StereoError::kUnsupported);
}

TEST(Rectifier, ImageOfTheWrongSizeIsAnError) {
  auto r = Rectifier::create(rig(0.0, {0, 0, 0}, {-0.1, 0, 0}));
  ASSERT_TRUE(r);
  cv::Mat l, rr;
  auto res = r->rectify(cv::Mat(100, 100, CV_8UC3), cv::Mat(100, 100, CV_8UC3), &l, &rr);
  ASSERT_FALSE(res);
  EXPECT_EQ(res.error().code, StereoError::kSizeMismatch);
  EXPECT_NE(res.error().message.find("320x240"), std::string::npos);
  auto empty = r->rectify(cv::Mat(), cv::Mat(), &l, &rr);
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().code, StereoError::kInvalidInput);
}

}  // namespace
}  // namespace argraph::stereo
