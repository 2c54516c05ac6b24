// Model files through assimp (OBJ, PLY, glTF/GLB, ...).
#include <argraph/render/model.h>

#include <filesystem>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <opencv2/imgcodecs.hpp>

namespace argraph::render {

namespace {

cv::Mat load_texture(const aiScene* scene, const aiMaterial* material,
                     const std::filesystem::path& dir) {
  aiString file;
  if (material->GetTexture(aiTextureType_DIFFUSE, 0, &file) != AI_SUCCESS &&
      material->GetTexture(aiTextureType_BASE_COLOR, 0, &file) != AI_SUCCESS) {
    return {};
  }
  if (const aiTexture* embedded = scene->GetEmbeddedTexture(file.C_Str())) {
    if (embedded->mHeight == 0) {  // compressed (PNG/JPEG bytes)
      cv::Mat bytes(1, int(embedded->mWidth), CV_8UC1, embedded->pcData);
      return cv::imdecode(bytes, cv::IMREAD_COLOR);
    }
    cv::Mat argb(int(embedded->mHeight), int(embedded->mWidth), CV_8UC4, embedded->pcData);
    return argb.clone();  // aiTexel is b, g, r, a: already BGRA
  }
  return cv::imread((dir / file.C_Str()).string(), cv::IMREAD_COLOR);
}

}  // namespace

RenderResult<Model> load_model(const std::string& path, double scale) {
  if (!std::filesystem::exists(path)) {
    return fail(RenderError::kModel, "model file '" + path + "' does not exist");
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_GenSmoothNormals | aiProcess_JoinIdenticalVertices |
                aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    return fail(RenderError::kModel,
                "model file '" + path + "' cannot be read: " + importer.GetErrorString());
  }
  const auto dir = std::filesystem::path(path).parent_path();
  Model model;
  model.name = path;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    ModelPart part;
    const bool has_uv = mesh->HasTextureCoords(0);
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      part.positions_m.insert(part.positions_m.end(),
                              {float(p.x * scale), float(p.y * scale), float(p.z * scale)});
      if (mesh->HasNormals()) {
        const aiVector3D& n = mesh->mNormals[v];
        part.normals.insert(part.normals.end(), {n.x, n.y, n.z});
      }
      if (has_uv) {
        const aiVector3D& t = mesh->mTextureCoords[0][v];
        part.uvs.insert(part.uvs.end(), {t.x, 1.0f - t.y});  // GL v up -> image row order
      }
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      part.indices.insert(part.indices.end(), {face.mIndices[0], face.mIndices[1], face.mIndices[2]});
    }
    if (part.indices.empty()) continue;
    if (mesh->mMaterialIndex < scene->mNumMaterials) {
      const aiMaterial* material = scene->mMaterials[mesh->mMaterialIndex];
      aiColor4D c;
      if (material->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS ||
          material->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS) {
        part.color_rgba = {c.r, c.g, c.b, c.a};
      }
      if (mesh->HasVertexColors(0) && mesh->mNumVertices > 0) {
        // Per-vertex colours (common in PLY): use their mean as the part colour.
        double s[4] = {0, 0, 0, 0};
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
          const aiColor4D& vc = mesh->mColors[0][v];
          s[0] += vc.r, s[1] += vc.g, s[2] += vc.b, s[3] += vc.a;
        }
        for (int i = 0; i < 4; ++i) part.color_rgba[size_t(i)] = float(s[i] / mesh->mNumVertices);
      }
      if (has_uv) part.texture_bgr = load_texture(scene, material, dir);
      if (part.texture_bgr.empty()) part.uvs.clear();
    }
    model.parts.push_back(std::move(part));
  }
  if (model.parts.empty()) {
    return fail(RenderError::kModel, "model file '" + path + "' has no triangles");
  }
  return model;
}

}  // namespace argraph::render
