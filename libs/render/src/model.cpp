#include <argraph/render/model.h>

#include <cmath>
#include <cstdlib>
#include <string>

namespace argraph::render {

std::size_t Model::triangle_count() const {
  std::size_t n = 0;
  for (const auto& p : parts) n += p.triangle_count();
  return n;
}

std::size_t Model::vertex_count() const {
  std::size_t n = 0;
  for (const auto& p : parts) n += p.positions_m.size() / 3;
  return n;
}

Model make_box(double size_x_m, double size_y_m, double size_z_m,
               std::array<float, 4> color_rgba) {
  const float h[3] = {float(size_x_m / 2), float(size_y_m / 2), float(size_z_m / 2)};
  ModelPart part;
  part.color_rgba = color_rgba;
  // Each face: the axis of its normal, the sign, and two tangent axes.
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const auto base = std::uint32_t(part.positions_m.size() / 3);
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& c : corners) {
        float p[3], n[3] = {0, 0, 0};
        p[axis] = float(sign) * h[axis];
        p[a] = c[0] * h[a];
        p[b] = c[1] * h[b];
        n[axis] = float(sign);
        part.positions_m.insert(part.positions_m.end(), p, p + 3);
        part.normals.insert(part.normals.end(), n, n + 3);
      }
      // Counter-clockwise seen from outside (a x b = axis direction for sign +1).
      if (sign > 0) {
        part.indices.insert(part.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      } else {
        part.indices.insert(part.indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
      }
    }
  }
  Model m;
  m.name = "box:" + std::to_string(size_x_m) + "," + std::to_string(size_y_m) + "," +
           std::to_string(size_z_m);
  m.parts.push_back(std::move(part));
  return m;
}

Model make_sphere(double radius_m, int stacks, int slices, std::array<float, 4> color_rgba) {
  ModelPart part;
  part.color_rgba = color_rgba;
  // The seam's two copies (j = 0 and j = slices) and each pole's copies get bit-identical
  // positions (sin(2 pi) and sin(pi) are not 0 in floating point), so that the mesh is closed
  // by position and the simplifier keeps its levels of detail closed (no cracks).
  for (int i = 0; i <= stacks; ++i) {
    const double theta = M_PI * i / stacks;
    const double sin_theta = (i == 0 || i == stacks) ? 0.0 : std::sin(theta);
    const double cos_theta = i == 0 ? 1.0 : i == stacks ? -1.0 : std::cos(theta);
    for (int j = 0; j <= slices; ++j) {
      const double phi = j == slices ? 0.0 : 2 * M_PI * j / slices;
      const float n[3] = {float(sin_theta * std::cos(phi)), float(cos_theta),
                          float(sin_theta * std::sin(phi))};
      part.normals.insert(part.normals.end(), n, n + 3);
      for (float c : n) part.positions_m.push_back(float(radius_m) * c);
      part.uvs.push_back(float(j) / float(slices));
      part.uvs.push_back(float(i) / float(stacks));
    }
  }
  const auto row = std::uint32_t(slices + 1);
  for (int i = 0; i < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      const std::uint32_t a = std::uint32_t(i) * row + std::uint32_t(j), b = a + row;
      if (i != 0) part.indices.insert(part.indices.end(), {a, a + 1, b});
      if (i != stacks - 1) part.indices.insert(part.indices.end(), {a + 1, b + 1, b});
    }
  }
  Model m;
  m.name = "sphere";
  m.parts.push_back(std::move(part));
  return m;
}

RenderResult<Model> load_model_spec(const std::string& spec) {
  if (spec.rfind("box:", 0) != 0) return load_model(spec);
  double s[3] = {0, 0, 0};
  const char* p = spec.c_str() + 4;
  for (int i = 0; i < 3; ++i) {
    char* end = nullptr;
    s[i] = std::strtod(p, &end);
    if (end == p || !(s[i] > 0) || !std::isfinite(s[i])) {
      return fail(RenderError::kModel, "model '" + spec +
                                           "': expected box:SX,SY,SZ with three positive sizes "
                                           "in metres");
    }
    p = end;
    if (i < 2) {
      if (*p != ',') return fail(RenderError::kModel, "model '" + spec + "': expected box:SX,SY,SZ");
      ++p;
    }
  }
  if (*p != '\0') return fail(RenderError::kModel, "model '" + spec + "': trailing text");
  return make_box(s[0], s[1], s[2]);
}

}  // namespace argraph::render
