#include <argraph/calib/errors.h>

namespace argraph::calib {

const char* to_string(Error code) {
  switch (code) {
    case Error::kInvalidInput: return "invalid_input";
    case Error::kTooFewViews: return "too_few_views";
    case Error::kTooFewPoints: return "too_few_points";
    case Error::kBoardNotFound: return "board_not_found";
    case Error::kDegenerate: return "degenerate";
    case Error::kSolverFailed: return "solver_failed";
    case Error::kQualityThreshold: return "quality_threshold";
    case Error::kIo: return "io";
    case Error::kParse: return "parse";
  }
  return "unknown";
}

}  // namespace argraph::calib
