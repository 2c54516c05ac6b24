#include "argraph/scene/scene_file.h"

#include <cstdio>
#include <filesystem>
#include <set>

#include <yaml-cpp/yaml.h>

namespace argraph::scene {

std::string SceneObjectSpec::model_spec() const {
  if (!model.empty()) return model;
  char buf[128];
  std::snprintf(buf, sizeof buf, "box:%.9g,%.9g,%.9g", box_m[0], box_m[1], box_m[2]);
  return buf;
}

Result<SceneDescription, SceneError> read_scene(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return fail(SceneError::kIo, "cannot open scene file '" + path + "'");
  } catch (const YAML::Exception& e) {
    return fail(SceneError::kParse, path + ": not valid YAML: " + e.what());
  }
  auto where = [&](const YAML::Node& n) {
    return path + ":" + std::to_string(n.Mark().line + 1) + ": ";
  };
  if (!root.IsMap() || root["format"].as<std::string>("") != "argraph.scene/1") {
    return fail(SceneError::kParse, path + ": expected 'format: argraph.scene/1'");
  }
  const YAML::Node objects = root["objects"];
  if (!objects || !objects.IsSequence()) {
    return fail(SceneError::kParse, path + ": expected a list 'objects:'");
  }
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  static const std::set<std::string> known = {"id", "role", "box", "model", "pose", "parent",
                                              "color", "drop", "placement", "occlusion"};
  SceneDescription scene;
  std::set<std::string> ids;
  for (const YAML::Node& o : objects) {
    if (!o.IsMap()) return fail(SceneError::kParse, where(o) + "each object must be a map");
    for (const auto& kv : o) {
      const std::string key = kv.first.as<std::string>("");
      if (!known.count(key)) {
        return fail(SceneError::kParse, where(kv.first) + "unknown key '" + key +
                                            "'; expected id, role, box, model, pose, parent, "
                                            "color, drop, placement or occlusion");
      }
    }
    SceneObjectSpec s;
    try {
      s.id = o["id"].as<std::string>("");
      if (s.id.empty()) return fail(SceneError::kInvalid, where(o) + "object without 'id'");
      if (!ids.insert(s.id).second) {
        return fail(SceneError::kInvalid, where(o["id"]) + "duplicate object id '" + s.id + "'");
      }
      const std::string role = o["role"].as<std::string>("virtual");
      if (role != "virtual" && role != "real") {
        return fail(SceneError::kInvalid, where(o["role"]) + "role '" + role +
                                              "'; expected virtual or real");
      }
      s.real = role == "real";
      if (o["box"]) {
        auto b = o["box"].as<std::vector<double>>();
        if (b.size() != 3 || b[0] <= 0 || b[1] <= 0 || b[2] <= 0) {
          return fail(SceneError::kInvalid, where(o["box"]) + "box must be 3 positive sizes (m)");
        }
        s.box_m = {b[0], b[1], b[2]};
      } else if (o["model"]) {
        std::filesystem::path m = o["model"].as<std::string>();
        if (m.is_relative()) m = dir / m;
        s.model = m.string();
      } else {
        return fail(SceneError::kInvalid, where(o) + "object '" + s.id + "' needs box: or model:");
      }
      if (o["pose"]) {
        auto p = o["pose"].as<std::vector<double>>();
        std::string text;
        for (std::size_t i = 0; i < p.size(); ++i) text += (i ? "," : "") + std::to_string(p[i]);
        auto pose = parse_pose(text);
        if (!pose) return fail(SceneError::kInvalid, where(o["pose"]) + pose.error().message);
        s.T_parent_object = *pose;
      }
      s.parent = o["parent"].as<std::string>("camera");
      if (s.parent != "camera" && s.parent != "world") {
        return fail(SceneError::kInvalid, where(o["parent"]) + "parent must be camera or world");
      }
      if (o["color"]) {
        auto c = o["color"].as<std::vector<float>>();
        if (c.size() != 4) return fail(SceneError::kInvalid, where(o["color"]) + "color needs RGBA");
        s.color_rgba = {c[0], c[1], c[2], c[3]};
      }
      s.drop = o["drop"].as<bool>(false);
      s.placement = o["placement"].as<std::string>("paper");
      if (s.placement != "paper" && s.placement != "fast") {
        return fail(SceneError::kInvalid, where(o["placement"]) + "placement must be paper or fast");
      }
      s.occlusion = o["occlusion"].as<std::string>("default");
    } catch (const YAML::Exception& e) {
      return fail(SceneError::kParse, where(o) + "object has a field of the wrong type: " +
                                          e.what());
    }
    scene.objects.push_back(std::move(s));
  }
  return scene;
}

}  // namespace argraph::scene
