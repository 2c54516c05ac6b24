#include <argraph/calib/registration.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include "cv_util.h"
#include "projection.h"

namespace argraph::calib {

bool RegistrationOptions::IsValid(std::string* error) const {
  auto bad = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (!(ransac_threshold_px > 0)) return bad("ransac_threshold_px must be > 0");
  if (ransac_max_iterations < 1) return bad("ransac_max_iterations must be >= 1");
  if (!(ransac_probability > 0 && ransac_probability < 1)) return bad("ransac_probability must be in (0, 1)");
  if (!(max_refine_iterations >= 1)) return bad("max_refine_iterations must be >= 1");
  if (!(final_inlier_threshold_px > 0)) return bad("final_inlier_threshold_px must be > 0");
  if (min_inliers < 4) return bad("min_inliers must be >= 4");
  if (!(adaptive_inlier_sigmas >= 0)) return bad("adaptive_inlier_sigmas must be >= 0");
  if (max_relabel_rounds < 0) return bad("max_relabel_rounds must be >= 0");
  if (!std::isfinite(loss_scale_px)) return bad("loss_scale_px must be finite");
  return true;
}

namespace {

using Vec3s = std::vector<Eigen::Vector3d>;
using Vec2s = std::vector<Eigen::Vector2d>;

struct ReprojectionCost {
  ReprojectionCost(const detail::Intrinsics& in, const Eigen::Vector3d& X, const Eigen::Vector2d& uv)
      : in_(in), X_(X), uv_(uv) {}
  template <class T>
  bool operator()(const T* pose, T* r) const {
    T X[3] = {T(X_.x()), T(X_.y()), T(X_.z())}, p[3], uv[2];
    ceres::AngleAxisRotatePoint(pose, X, p);
    p[0] += pose[3];
    p[1] += pose[4];
    p[2] += pose[5];
    if (!detail::project_point(in_, p, uv)) return false;
    r[0] = uv[0] - T(uv_.x());
    r[1] = uv[1] - T(uv_.y());
    return true;
  }
  detail::Intrinsics in_;
  Eigen::Vector3d X_;
  Eigen::Vector2d uv_;
};

std::array<double, 6> to_params(const scene::Pose& T) {
  std::array<double, 6> x{};
  Eigen::Matrix3d R = T.linear();
  ceres::RotationMatrixToAngleAxis(R.data(), x.data());  // column-major, as Eigen
  x[3] = T.translation().x();
  x[4] = T.translation().y();
  x[5] = T.translation().z();
  return x;
}

scene::Pose from_params(const std::array<double, 6>& x) {
  Eigen::Matrix3d R;
  ceres::AngleAxisToRotationMatrix(x.data(), R.data());
  scene::Pose T = scene::Pose::Identity();
  T.linear() = R;
  T.translation() = Eigen::Vector3d(x[3], x[4], x[5]);
  return T;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// Left Jacobian of SO(3): exp(phi + d) ~= exp(J_l(phi) d) exp(phi).
Eigen::Matrix3d left_jacobian(const Eigen::Vector3d& phi) {
  const double th = phi.norm();
  const Eigen::Matrix3d S = skew(phi);
  if (th < 1e-8) return Eigen::Matrix3d::Identity() + 0.5 * S;
  return Eigen::Matrix3d::Identity() + (1 - std::cos(th)) / (th * th) * S +
         (th - std::sin(th)) / (th * th * th) * S * S;
}

CalibResult<void> validate(const Vec3s& pts, const Vec2s& px, const scene::CameraModel& camera,
                           const RegistrationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "registration options: " + why);
  if (!camera.IsValid(&why)) return fail(Error::kInvalidInput, "camera: " + why);
  if (camera.D.size() > 8) {
    for (size_t i = 8; i < camera.D.size(); ++i)
      if (camera.D[i] != 0)
        return fail(Error::kInvalidInput, "camera: only plumb_bob / rational distortion (<= 8 coefficients) is supported");
  }
  if (pts.size() != px.size())
    return fail(Error::kInvalidInput, "registration: " + std::to_string(pts.size()) + " model points but " +
                                          std::to_string(px.size()) + " pixels");
  if (pts.size() < 4)
    return fail(Error::kTooFewPoints, "registration needs at least 4 landmarks, got " + std::to_string(pts.size()));
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!detail::finite(pts[i])) return fail(Error::kInvalidInput, "model point " + std::to_string(i) + " is not finite");
    if (!detail::finite(px[i])) return fail(Error::kInvalidInput, "pixel " + std::to_string(i) + " is not finite");
  }
  const Eigen::Vector3d s = detail::spread(pts);
  if (!(s[0] > 1e-9)) return fail(Error::kDegenerate, "registration: all model points coincide");
  if (s[1] < 1e-3 * s[0])
    return fail(Error::kDegenerate, "registration: the model points are collinear (spread " + std::to_string(s[1]) +
                                        " m across the line of " + std::to_string(s[0]) + " m)");
  return {};
}

void compute_residuals(const Vec3s& pts, const Vec2s& px, const detail::Intrinsics& in, const scene::Pose& T,
                       std::vector<double>* res, std::vector<bool>* behind) {
  res->resize(pts.size());
  behind->assign(pts.size(), false);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d p = T * pts[i];
    double uv[2];
    if (!detail::project_point(in, p.data(), uv)) {
      (*res)[i] = std::numeric_limits<double>::infinity();
      (*behind)[i] = true;
      continue;
    }
    (*res)[i] = std::hypot(uv[0] - px[i].x(), uv[1] - px[i].y());
  }
}

double rms_of(const std::vector<double>& res, const std::vector<bool>& inl) {
  double ss = 0;
  int n = 0;
  for (size_t i = 0; i < res.size(); ++i)
    if (inl[i]) {
      ss += res[i] * res[i];
      ++n;
    }
  return n ? std::sqrt(ss / n) : -1;
}

// Ceres refinement over the inliers, then residuals, inlier relabelling and covariance.
CalibResult<Registration> refine(const Vec3s& pts, const Vec2s& px, const scene::CameraModel& camera,
                                 const scene::Pose& T_guess, std::vector<bool> inliers,
                                 const RegistrationOptions& options, Registration reg) {
  const detail::Intrinsics in = detail::intrinsics_of(camera.K, camera.D);
  std::vector<bool> behind;
  compute_residuals(pts, px, in, T_guess, &reg.residuals_px, &behind);
  for (size_t i = 0; i < pts.size(); ++i)
    if (behind[i]) inliers[i] = false;
  reg.summary.initial_rms_px = rms_of(reg.residuals_px, inliers);
  std::array<double, 6> x = to_params(T_guess);
  std::unique_ptr<ceres::Problem> problem;
  double final_threshold = options.final_inlier_threshold_px;
  double loss_scale = options.loss_scale_px;
  bool plain_least_squares = false;
  auto build_and_solve = [&]() -> int {
    ceres::Problem::Options po;
    problem = std::make_unique<ceres::Problem>(po);
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!inliers[i]) continue;
      auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 6>(new ReprojectionCost(in, pts[i], px[i]));
      ceres::LossFunction* loss =
          options.loss_scale_px > 0 && !plain_least_squares ? new ceres::HuberLoss(loss_scale) : nullptr;
      problem->AddResidualBlock(cost, loss, x.data());
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = options.max_refine_iterations;
    so.logging_type = ceres::SILENT;
    so.num_threads = 1;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(so, problem.get(), &summary);
    return summary.IsSolutionUsable() ? static_cast<int>(summary.iterations.size()) : -1;
  };
  // Robust noise sigma from the residuals of the current inliers: the median residual norm
  // of 2D Gaussian noise is 1.1774 sigma; sqrt(2n / (2n - 6)) undoes the shrinking of the
  // residuals by the 6 fitted pose parameters.
  auto robust_sigma = [&](const std::vector<double>& res) {
    std::vector<double> in_res;
    for (size_t i = 0; i < pts.size(); ++i)
      if (inliers[i] && std::isfinite(res[i])) in_res.push_back(res[i]);
    if (in_res.size() < 4) return 0.0;
    std::nth_element(in_res.begin(), in_res.begin() + in_res.size() / 2, in_res.end());
    const double n2 = 2.0 * static_cast<double>(in_res.size());
    return in_res[in_res.size() / 2] / 1.1774 * std::sqrt(n2 / std::max(1.0, n2 - 6));
  };
  auto threshold_for = [&](double sigma) {
    return std::max(options.final_inlier_threshold_px, options.adaptive_inlier_sigmas * sigma);
  };
  // Re-labels with the pose x; returns whether the inlier set changed. Too few would-be
  // inliers leave the set as it is.
  auto relabel = [&](double* threshold) {
    std::vector<double> res;
    compute_residuals(pts, px, in, from_params(x), &res, &behind);
    const double sigma = options.adaptive_inlier_sigmas > 0 ? robust_sigma(res) : 0.0;
    *threshold = threshold_for(sigma);
    // Huber at 1.345 sigma keeps 95% of least squares' efficiency on Gaussian noise.
    if (options.loss_scale_px > 0) loss_scale = std::max(options.loss_scale_px, 1.345 * sigma);
    std::vector<bool> next(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) next[i] = !behind[i] && res[i] <= *threshold;
    if (next == inliers || std::count(next.begin(), next.end(), true) < options.min_inliers) return false;
    inliers = next;
    return true;
  };
  if (options.refine) {
    const int iters = build_and_solve();
    if (iters < 0) return fail(Error::kSolverFailed, "registration: Ceres refinement found no usable solution");
    reg.summary.refine_iterations = iters;
    // Robust stage: re-label with the refined pose (threshold adapted to the noise) and
    // re-solve until the inlier set is stable.
    for (int round = 0; round < options.max_relabel_rounds; ++round) {
      const double previous_loss_scale = loss_scale;
      const bool changed = relabel(&final_threshold);
      // An unchanged set is solved again only once, for the first noise-adapted loss scale.
      if (!changed && (round > 0 || loss_scale == previous_loss_scale)) break;
      const int more = build_and_solve();
      if (more < 0) return fail(Error::kSolverFailed, "registration: Ceres refinement found no usable solution");
      reg.summary.refine_iterations += more;
    }
    // Final stage: plain least squares over the inliers (the maximum-likelihood pose for
    // Gaussian pixel noise once the outliers are gone), re-labelled from each least-squares
    // pose until the set is stable, so that the reported inliers, residual RMS and covariance
    // all belong to this last fit.
    if (options.final_least_squares && options.loss_scale_px > 0) {
      plain_least_squares = true;
      relabel(&final_threshold);
      for (int round = 0; round <= options.max_relabel_rounds; ++round) {
        const int more = build_and_solve();
        if (more < 0) return fail(Error::kSolverFailed, "registration: Ceres refinement found no usable solution");
        reg.summary.refine_iterations += more;
        reg.summary.least_squares_inliers = true;
        if (round == options.max_relabel_rounds || !relabel(&final_threshold)) break;
      }
    }
  }
  reg.summary.inlier_threshold_px = options.refine ? final_threshold : options.ransac_threshold_px;
  reg.T_camera_object = from_params(x);
  compute_residuals(pts, px, in, reg.T_camera_object, &reg.residuals_px, &behind);
  for (size_t i = 0; i < pts.size(); ++i) {
    if (behind[i] && inliers[i])
      return fail(Error::kDegenerate, "registration: model point " + std::to_string(i) + " lies behind the camera");
    // Without the final least-squares pass the inliers are re-labelled from the last robust
    // pose; with it they are exactly the points that fit (and the covariance) used.
    if (options.refine && !reg.summary.least_squares_inliers)
      inliers[i] = !behind[i] && reg.residuals_px[i] <= final_threshold;
  }
  // All points behind the camera (only possible when refined from a bad guess).
  reg.inliers = inliers;
  const int n_in = static_cast<int>(std::count(inliers.begin(), inliers.end(), true));
  reg.summary.num_inliers = n_in;
  reg.summary.rms_px = rms_of(reg.residuals_px, inliers);
  const int n_behind = static_cast<int>(std::count(behind.begin(), behind.end(), true));
  if (n_in < options.min_inliers && n_behind > 0)
    return fail(Error::kDegenerate, "registration: " + std::to_string(n_behind) + " of " + std::to_string(pts.size()) +
                                        " model points lie behind the camera; only " + std::to_string(n_in) +
                                        " fit (need " + std::to_string(options.min_inliers) + ")");
  if (n_in < options.min_inliers)
    return fail(Error::kSolverFailed, "registration: only " + std::to_string(n_in) + " of " +
                                          std::to_string(pts.size()) + " points fit (need " +
                                          std::to_string(options.min_inliers) + ")");
  for (size_t i = 0; i < pts.size(); ++i)
    if ((reg.T_camera_object * pts[i]).z() <= 0 && inliers[i])
      return fail(Error::kDegenerate, "registration: model point " + std::to_string(i) + " lies behind the camera");

  if (options.compute_covariance && options.refine && n_in > 3) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{x.data(), x.data()}};
    if (cov.Compute(blocks, problem.get())) {
      Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
      cov.GetCovarianceBlock(x.data(), x.data(), C.data());
      const double dof = std::max(1, 2 * n_in - 6);
      double ss = 0;
      for (size_t i = 0; i < pts.size(); ++i)
        if (inliers[i]) ss += reg.residuals_px[i] * reg.residuals_px[i];
      const double sigma2 = ss / dof;
      Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Identity();
      J.topLeftCorner<3, 3>() = left_jacobian(Eigen::Vector3d(x[0], x[1], x[2]));
      reg.covariance = sigma2 * J * C * J.transpose();
      reg.summary.covariance_ok = reg.covariance.allFinite();
    }
  }
  return reg;
}

std::string refine_description(const RegistrationSummary& s) {
  std::ostringstream o;
  o << "Ceres (Huber" << (s.least_squares_inliers ? ", then least squares on the inliers" : "") << ") "
    << s.refine_iterations << " iterations, inlier threshold " << s.inlier_threshold_px << " px";
  return o.str();
}

}  // namespace

Eigen::Vector2d project_px(const scene::CameraModel& camera, const Eigen::Vector3d& p_camera_m) {
  const detail::Intrinsics in = detail::intrinsics_of(camera.K, camera.D);
  double uv[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  detail::project_point(in, p_camera_m.data(), uv);
  return {uv[0], uv[1]};
}

double rotation_error_deg(const scene::Pose& a, const scene::Pose& b) {
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(a.linear().transpose() * b.linear()));
  return std::abs(aa.angle()) * 180.0 / M_PI;
}

double translation_error_m(const scene::Pose& a, const scene::Pose& b) {
  return (a.translation() - b.translation()).norm();
}

CalibResult<Registration> register_landmarks(const Vec3s& pts, const Vec2s& px, const scene::CameraModel& camera,
                                             const RegistrationOptions& options) {
  if (auto v = validate(pts, px, camera, options); !v) return fail(v.error().code, v.error().message);
  Registration reg;
  reg.summary.num_points = static_cast<int>(pts.size());
  // Bearing vectors through the distortion model.
  opengv::bearingVectors_t bearings;
  opengv::points_t points;
  try {
    std::vector<cv::Point2d> in(px.size()), out;
    for (size_t i = 0; i < px.size(); ++i) in[i] = {px[i].x(), px[i].y()};
    cv::undistortPoints(in, out, detail::camera_matrix(camera), detail::dist_coeffs(camera));
    for (size_t i = 0; i < px.size(); ++i) {
      bearings.push_back(Eigen::Vector3d(out[i].x, out[i].y, 1.0).normalized());
      points.push_back(pts[i]);
    }
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, std::string("registration: undistortPoints failed: ") + e.what());
  }
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  std::vector<bool> inliers(pts.size(), true);
  opengv::transformation_t T_object_camera;
  // OpenGV samples 4 points for Kneip's P3P (3 + 1 to choose among its solutions) and 6 for
  // EPnP; with fewer than 6 points P3P is used either way.
  const bool use_epnp = options.solver == MinimalSolver::kEpnp && pts.size() >= 6;
  const bool ransac = options.use_ransac || pts.size() < 6;
  std::ostringstream term;
  if (ransac) {
    using Problem = opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;
    auto problem = std::make_shared<Problem>(
        adapter, use_epnp ? Problem::EPNP : Problem::KNEIP, false);
    opengv::sac::Ransac<Problem> sac;
    sac.sac_model_ = problem;
    const double f = 0.5 * (camera.fx() + camera.fy());
    sac.threshold_ = 1.0 - std::cos(std::atan(options.ransac_threshold_px / f));
    sac.max_iterations_ = options.ransac_max_iterations;
    sac.probability_ = options.ransac_probability;
    if (!sac.computeModel() || static_cast<int>(sac.inliers_.size()) < options.min_inliers)
      return fail(Error::kSolverFailed, "registration: RANSAC found no pose that " + std::to_string(options.min_inliers) +
                                            " of " + std::to_string(pts.size()) + " points agree with within " +
                                            std::to_string(options.ransac_threshold_px) + " px");
    reg.summary.ransac_iterations = sac.iterations_;
    inliers.assign(pts.size(), false);
    for (int i : sac.inliers_) inliers[static_cast<size_t>(i)] = true;
    T_object_camera = sac.model_coefficients_;
    if (!options.refine) {
      adapter.sett(T_object_camera.col(3));
      adapter.setR(T_object_camera.block<3, 3>(0, 0));
      T_object_camera = opengv::absolute_pose::optimize_nonlinear(adapter, sac.inliers_);
    }
    term << "RANSAC (" << (use_epnp ? "EPnP" : "P3P Kneip") << ") "
         << sac.inliers_.size() << "/" << pts.size() << " inliers after " << sac.iterations_ << " iterations";
  } else {
    T_object_camera = opengv::absolute_pose::epnp(adapter);
    term << "EPnP on all " << pts.size() << " points";
  }
  if (!T_object_camera.allFinite()) return fail(Error::kSolverFailed, "registration: the minimal solver failed");
  scene::Pose T_oc = scene::Pose::Identity();
  T_oc.linear() = T_object_camera.block<3, 3>(0, 0);
  T_oc.translation() = T_object_camera.col(3);
  // Re-orthonormalise (EPnP may be slightly off SO(3)).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(T_oc.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  T_oc.linear() = svd.matrixU() * svd.matrixV().transpose();
  auto out = refine(pts, px, camera, T_oc.inverse(), inliers, options, std::move(reg));
  if (!out) return out;
  term << "; " << (options.refine ? refine_description(out->summary) : std::string("no refinement"))
       << "; RMS " << out->summary.rms_px << " px over " << out->summary.num_inliers << " inliers";
  out->summary.termination = term.str();
  return out;
}

CalibResult<Registration> refine_registration(const Vec3s& pts, const Vec2s& px, const scene::CameraModel& camera,
                                              const scene::Pose& T_camera_object_guess,
                                              const RegistrationOptions& options) {
  if (auto v = validate(pts, px, camera, options); !v) return fail(v.error().code, v.error().message);
  Registration reg;
  reg.summary.num_points = static_cast<int>(pts.size());
  RegistrationOptions o = options;
  o.refine = true;
  auto out = refine(pts, px, camera, T_camera_object_guess, std::vector<bool>(pts.size(), true), o, std::move(reg));
  if (!out) return out;
  out->summary.termination = "refined from a pose guess: " + refine_description(out->summary) + "; RMS " +
                             std::to_string(out->summary.rms_px) + " px over " +
                             std::to_string(out->summary.num_inliers) + " inliers";
  return out;
}

}  // namespace argraph::calib
