#include <argraph/calib/pointer.h>

#include <cmath>
#include <sstream>

#include <ceres/ceres.h>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <opengv/point_cloud/PointCloudAdapter.hpp>
#include <opengv/point_cloud/methods.hpp>

#include "cv_util.h"

namespace argraph::calib {

bool PivotOptions::IsValid(std::string* error) const {
  auto bad = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (min_poses < 3) return bad("min_poses must be >= 3");
  if (!(min_rotation_spread_deg >= 0)) return bad("min_rotation_spread_deg must be >= 0");
  if (refine_nonlinear && !(loss_scale_m > 0)) return bad("loss_scale_m must be > 0");
  if (!(max_rms_m > 0)) return bad("max_rms_m must be > 0");
  return true;
}

bool PointRegistrationOptions::IsValid(std::string* error) const {
  if (min_points < 3) {
    if (error) *error = "min_points must be >= 3";
    return false;
  }
  if (!(min_spread_m > 0)) {
    if (error) *error = "min_spread_m must be > 0";
    return false;
  }
  return true;
}

namespace {

struct PivotCost {
  PivotCost(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : R_(R), t_(t) {}
  template <class T>
  bool operator()(const T* tip, const T* pivot, T* r) const {
    for (int i = 0; i < 3; ++i)
      r[i] = T(R_(i, 0)) * tip[0] + T(R_(i, 1)) * tip[1] + T(R_(i, 2)) * tip[2] + T(t_(i)) - pivot[i];
    return true;
  }
  Eigen::Matrix3d R_;
  Eigen::Vector3d t_;
};

bool finite_pose(const scene::Pose& T) { return T.matrix().allFinite(); }

}  // namespace

CalibResult<PivotResult> calibrate_pivot(const std::vector<scene::Pose>& poses, const PivotOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "pivot options: " + why);
  if (static_cast<int>(poses.size()) < options.min_poses)
    return fail(Error::kTooFewViews, "pivot calibration needs at least " + std::to_string(options.min_poses) +
                                         " pointer poses, got " + std::to_string(poses.size()));
  for (size_t i = 0; i < poses.size(); ++i) {
    if (!finite_pose(poses[i])) return fail(Error::kInvalidInput, "pivot: pose " + std::to_string(i) + " is not finite");
    const Eigen::Matrix3d R = poses[i].linear();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6)
      return fail(Error::kInvalidInput, "pivot: pose " + std::to_string(i) + " has no rotation matrix");
  }
  PivotResult out;
  for (const auto& T : poses)
    out.rotation_spread_deg = std::max(
        out.rotation_spread_deg,
        Eigen::AngleAxisd(Eigen::Matrix3d(poses[0].linear().transpose() * T.linear())).angle() * 180.0 / M_PI);
  if (out.rotation_spread_deg < options.min_rotation_spread_deg)
    return fail(Error::kDegenerate, "pivot: the pointer rotated only " + std::to_string(out.rotation_spread_deg) +
                                        " deg over the poses, need >= " +
                                        std::to_string(options.min_rotation_spread_deg) + " deg");
  // Linear least squares: R_i * tip - pivot = -t_i.
  const int n = static_cast<int>(poses.size());
  Eigen::MatrixXd A(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    A.block<3, 3>(3 * i, 0) = poses[static_cast<size_t>(i)].linear();
    A.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -poses[static_cast<size_t>(i)].translation();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  if (!(sv(5) > 1e-9 * sv(0)))
    return fail(Error::kDegenerate, "pivot: the poses do not constrain the tip (rotations about one axis only?)");
  const Eigen::VectorXd x = svd.solve(b);
  double tip[3] = {x(0), x(1), x(2)}, piv[3] = {x(3), x(4), x(5)};
  std::ostringstream term;
  term << "linear least squares on " << n << " poses (condition " << sv(0) / sv(5) << ")";
  if (options.refine_nonlinear) {
    ceres::Problem problem;
    for (const auto& T : poses)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PivotCost, 3, 3, 3>(
                                   new PivotCost(T.linear(), T.translation())),
                               new ceres::HuberLoss(options.loss_scale_m), tip, piv);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.logging_type = ceres::SILENT;
    so.max_num_iterations = 50;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) return fail(Error::kSolverFailed, "pivot: Ceres refinement failed");
    term << ", then Ceres (Huber " << options.loss_scale_m << " m) " << summary.iterations.size() << " iterations";
  }
  out.p_pointer_tip_m = Eigen::Vector3d(tip[0], tip[1], tip[2]);
  out.p_world_pivot_m = Eigen::Vector3d(piv[0], piv[1], piv[2]);
  double ss = 0;
  for (const auto& T : poses) {
    const double r = (T * out.p_pointer_tip_m - out.p_world_pivot_m).norm();
    out.residuals_m.push_back(r);
    ss += r * r;
  }
  out.rms_m = std::sqrt(ss / n);
  out.meets_quality = out.rms_m <= options.max_rms_m;
  term << "; RMS " << out.rms_m << " m " << (out.meets_quality ? "<=" : ">") << " threshold " << options.max_rms_m
       << " m";
  out.termination = term.str();
  return out;
}

CalibResult<PointRegistration> register_points(const std::vector<Eigen::Vector3d>& obj,
                                               const std::vector<Eigen::Vector3d>& world,
                                               const PointRegistrationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "point registration options: " + why);
  if (obj.size() != world.size())
    return fail(Error::kInvalidInput, "point registration: " + std::to_string(obj.size()) + " model landmarks but " +
                                          std::to_string(world.size()) + " touched points");
  if (static_cast<int>(obj.size()) < options.min_points)
    return fail(Error::kTooFewPoints, "point registration needs at least " + std::to_string(options.min_points) +
                                          " landmarks, got " + std::to_string(obj.size()));
  for (size_t i = 0; i < obj.size(); ++i) {
    if (!detail::finite(obj[i])) return fail(Error::kInvalidInput, "model landmark " + std::to_string(i) + " is not finite");
    if (!detail::finite(world[i])) return fail(Error::kInvalidInput, "touched point " + std::to_string(i) + " is not finite");
  }
  for (const auto* cloud : {&obj, &world}) {
    const Eigen::Vector3d s = detail::spread(*cloud);
    const char* name = cloud == &obj ? "model landmarks" : "touched points";
    if (s[0] < options.min_spread_m)
      return fail(Error::kDegenerate, std::string("point registration: the ") + name + " coincide");
    if (s[1] < options.min_spread_m)
      return fail(Error::kDegenerate, std::string("point registration: the ") + name + " are collinear");
  }
  PointRegistration out;
  if (options.method == PointRegistrationMethod::kArun) {
    opengv::points_t p1(world.begin(), world.end()), p2(obj.begin(), obj.end());
    opengv::point_cloud::PointCloudAdapter adapter(p1, p2);
    const opengv::transformation_t T = opengv::point_cloud::threept_arun(adapter);
    out.T_world_object.linear() = T.block<3, 3>(0, 0);
    out.T_world_object.translation() = T.col(3);
  } else {
    Eigen::Matrix3Xd src(3, obj.size()), dst(3, obj.size());
    for (size_t i = 0; i < obj.size(); ++i) {
      src.col(static_cast<Eigen::Index>(i)) = obj[i];
      dst.col(static_cast<Eigen::Index>(i)) = world[i];
    }
    out.T_world_object.matrix() = Eigen::umeyama(src, dst, false);
  }
  if (!out.T_world_object.matrix().allFinite() || out.T_world_object.linear().determinant() < 0.5)
    return fail(Error::kSolverFailed, "point registration: no proper rotation found");
  double ss = 0;
  for (size_t i = 0; i < obj.size(); ++i) {
    const double r = (out.T_world_object * obj[i] - world[i]).norm();
    out.residuals_m.push_back(r);
    ss += r * r;
  }
  out.rms_m = std::sqrt(ss / static_cast<double>(obj.size()));
  return out;
}

}  // namespace argraph::calib
