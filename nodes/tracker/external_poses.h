#pragma once
// Recordings of an external 6-DOF tracker (the paper's magnetic tracker) for the tracker node
// to replay on /tf: a CSV file (calib::read_pose_stream) or an MCAP file recorded by
// `argraph bag record` (or any writer) holding foxglove.FrameTransforms or
// foxglove.FrameTransform messages (FlatBuffers encoding). Read with libs/bag's streaming
// reader, so a file whose recorder was killed is read up to its last intact record (the
// damage is reported in `warnings`). Thread-safe (no shared state).

#include <string>
#include <vector>

#include <argraph/calib/point_files.h>
#include <argraph/core/expected.h>

namespace argraph::tracker {

enum class ExternalPosesError {
  kIo,     // the file cannot be opened or read
  kParse,  // malformed CSV, not an MCAP file, or no usable pose in it
};

struct ExternalRecording {
  /// Readings sorted by stamp_ns (stable: equal stamps keep file order). From MCAP: the
  /// stamp is the transform's timestamp (capture time), or the message log time when the
  /// transform has none; parent_frame and child_frame as recorded.
  std::vector<calib::StampedPose> poses;
  /// What was skipped and why (malformed messages, damage at the end of the file).
  std::vector<std::string> warnings;
};

/// Reads `path`: MCAP when it starts with the MCAP magic, CSV otherwise. For MCAP, `topic`
/// selects the channel ("" = every channel with a FrameTransform(s) schema). Fails with a
/// message naming the file (and, for MCAP without poses, the channels it has).
Result<ExternalRecording, ExternalPosesError> read_external_poses(const std::string& path,
                                                                  const std::string& topic = "");

}  // namespace argraph::tracker
