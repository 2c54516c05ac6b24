#pragma once
// Scene files: the real and virtual objects of an experiment (format: argraph.scene/1).
//
//   format: argraph.scene/1
//   objects:
//     - id: cube_red              # unique
//       role: virtual             # virtual | real (a registered model: phantom + collider)
//       box: [0.04, 0.04, 0.04]   # box sizes in metres, centred at the object origin ...
//       model: models/mug.obj     # ... or a model file (relative to the scene file)
//       pose: [x, y, z, qx, qy, qz, qw]  # T_parent_object, metres
//       parent: camera            # frame of the pose: camera (optical) or world
//       color: [1, 0.2, 0.2, 1]   # RGBA 0..1 (objects without their own material)
//       drop: true                # virtual: ask the placement solver to drop it
//       placement: paper          # paper | fast
//       occlusion: default        # default | none | model | zbuffer | mesh | mixed
//
// Errors name the file, the line and the field. Thread-safe (no shared state).

#include <array>
#include <string>
#include <vector>

#include <argraph/core/expected.h>
#include <argraph/scene/pose.h>

namespace argraph::scene {

enum class SceneError { kIo, kParse, kInvalid };

struct SceneObjectSpec {
  std::string id;
  bool real = false;
  std::array<double, 3> box_m{0, 0, 0};  // all zero when `model` is used
  std::string model;                     // absolute path after loading; empty for boxes
  Pose T_parent_object = Pose::Identity();
  std::string parent = "camera";
  std::array<float, 4> color_rgba{0.8f, 0.8f, 0.8f, 1.0f};
  bool drop = false;
  std::string placement = "paper";
  std::string occlusion = "default";
  /// "box:SX,SY,SZ" or the model path (what render::load_model_spec() takes).
  std::string model_spec() const;
};

struct SceneDescription {
  std::vector<SceneObjectSpec> objects;
};

Result<SceneDescription, SceneError> read_scene(const std::string& path);

}  // namespace argraph::scene
