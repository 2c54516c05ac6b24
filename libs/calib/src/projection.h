#pragma once
// Internal: the pinhole + distortion projection (OpenCV's plumb_bob / rational model),
// templated for Ceres autodiff.

#include <array>
#include <vector>

namespace argraph::calib::detail {

/// Intrinsics in a flat array: fx fy cx cy skew k1 k2 p1 p2 k3 k4 k5 k6.
using Intrinsics = std::array<double, 13>;

inline Intrinsics intrinsics_of(const std::array<double, 9>& K, const std::vector<double>& D) {
  Intrinsics in{};
  in[0] = K[0];
  in[1] = K[4];
  in[2] = K[2];
  in[3] = K[5];
  in[4] = K[1];
  for (size_t i = 0; i < D.size() && i < 8; ++i) in[5 + i] = D[i];
  return in;
}

/// p: point in the camera frame; writes pixel (u, v). Returns false when z <= 0.
template <class T>
bool project_point(const Intrinsics& in, const T* p, T* uv) {
  if (!(p[2] > T(0))) return false;
  const T x = p[0] / p[2], y = p[1] / p[2];
  const T r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const T radial = (T(1) + in[5] * r2 + in[6] * r4 + in[9] * r6) /
                   (T(1) + in[10] * r2 + in[11] * r4 + in[12] * r6);
  const T xd = x * radial + T(2 * in[7]) * x * y + in[8] * (r2 + T(2) * x * x);
  const T yd = y * radial + in[7] * (r2 + T(2) * y * y) + T(2 * in[8]) * x * y;
  uv[0] = in[0] * xd + in[4] * yd + in[2];
  uv[1] = in[1] * yd + in[3];
  return true;
}

}  // namespace argraph::calib::detail
