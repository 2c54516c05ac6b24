#pragma once
// Triangle models on the CPU side: what the renderer uploads. Positions in the model's own
// frame (metres), normals unit length in the same frame, texture coordinates with v = 0 at
// the top row of the texture image (OpenCV row order). Plain values: thread-safe as values.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/render/error.h>

namespace argraph::render {

/// One material's triangles.
struct ModelPart {
  std::vector<float> positions_m;       // x y z per vertex
  std::vector<float> normals;           // x y z per vertex (same count), or empty (flat)
  std::vector<float> uvs;               // u v per vertex, or empty (no texture)
  std::vector<std::uint32_t> indices;   // 3 per triangle
  std::array<float, 4> color_rgba{0.8f, 0.8f, 0.8f, 1.0f};  // diffuse colour, 0..1
  cv::Mat texture_bgr;                  // CV_8UC3 or CV_8UC4 diffuse texture, or empty
  std::size_t triangle_count() const { return indices.size() / 3; }
};

struct Model {
  std::string name;  // file name or "box:..." for the log
  std::vector<ModelPart> parts;
  std::size_t triangle_count() const;
  std::size_t vertex_count() const;
};

/// An axis-aligned box centred at the origin, sizes in metres (24 vertices, 12 triangles,
/// outward normals). Sizes must be > 0 (checked by the renderer when uploading).
Model make_box(double size_x_m, double size_y_m, double size_z_m,
               std::array<float, 4> color_rgba = {0.8f, 0.8f, 0.8f, 1.0f});

/// A UV sphere centred at the origin with stacks * slices * 2 triangles (less the poles'
/// degenerate ones); stacks >= 2, slices >= 3.
Model make_sphere(double radius_m, int stacks, int slices,
                  std::array<float, 4> color_rgba = {0.8f, 0.8f, 0.8f, 1.0f});

/// Loads OBJ, PLY, glTF/GLB (anything assimp reads) with triangulation, smooth normals where
/// the file has none, and node transforms baked in; materials give colours and diffuse
/// textures (external files next to the model, or embedded in GLB). `scale` multiplies
/// positions (e.g. 0.001 for millimetre files). Fails with kModel naming the file.
RenderResult<Model> load_model(const std::string& path, double scale = 1.0);

/// "box:SX,SY,SZ" (metres) or a model file path.
RenderResult<Model> load_model_spec(const std::string& spec);

}  // namespace argraph::render
