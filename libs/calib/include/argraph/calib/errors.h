#pragma once
// Error codes shared by every function of argraph::calib. Each failure carries a message that
// names the input (file, view index, point index) and what was expected.

#include <argraph/core/expected.h>

namespace argraph::calib {

enum class Error {
  kInvalidInput,      // NaN/inf values, bad options, mismatched counts, empty images
  kTooFewViews,       // fewer calibration views (or pointer poses) than the options require
  kTooFewPoints,      // fewer correspondences than the solver needs
  kBoardNotFound,     // the calibration board / markers were not detected
  kDegenerate,        // collinear or coincident points, no rotation, points behind the camera
  kSolverFailed,      // RANSAC found no consensus, or the refinement did not converge
  kQualityThreshold,  // the result misses its own quality threshold (never written)
  kIo,                // a file cannot be read or written
  kParse,             // a file has the wrong format
};

/// A stable, lower-case name for the code ("too_few_views"), for logs and --json output.
const char* to_string(Error code);

template <class T>
using CalibResult = Result<T, Error>;

}  // namespace argraph::calib
