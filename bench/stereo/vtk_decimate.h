#pragma once
// VTK's quadric decimation (vtkQuadricDecimation, Garland-Heckbert as PCL's
// MeshQuadricDecimationVTK wraps it), as a peer of meshoptimizer in bench_stereo only.
#include <cstddef>

#include <argraph/stereo/depth_mesh.h>

namespace argraph::bench {

/// Decimates `in` to about `target_triangles`; false when built without VTK.
bool vtk_quadric_decimate(const stereo::DepthMesh& in, std::size_t target_triangles,
                          stereo::DepthMesh* out);

}  // namespace argraph::bench
