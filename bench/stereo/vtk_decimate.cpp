#include "vtk_decimate.h"

#include <vtkCellArray.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkQuadricDecimation.h>
#include <vtkSmartPointer.h>

namespace argraph::bench {

bool vtk_quadric_decimate(const stereo::DepthMesh& in, std::size_t target, stereo::DepthMesh* out) {
  vtkNew<vtkPoints> points;
  points->SetNumberOfPoints(vtkIdType(in.vertex_count()));
  for (std::size_t i = 0; i < in.vertex_count(); ++i)
    points->SetPoint(vtkIdType(i), in.vertices_m[3 * i], in.vertices_m[3 * i + 1],
                     in.vertices_m[3 * i + 2]);
  vtkNew<vtkCellArray> polys;
  for (std::size_t t = 0; t < in.triangle_count(); ++t) {
    const vtkIdType ids[3] = {in.indices[3 * t], in.indices[3 * t + 1], in.indices[3 * t + 2]};
    polys->InsertNextCell(3, ids);
  }
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(points);
  poly->SetPolys(polys);
  vtkNew<vtkQuadricDecimation> dec;
  dec->SetInputData(poly);
  const double n = double(in.triangle_count());
  dec->SetTargetReduction(n > double(target) ? 1.0 - double(target) / n : 0.0);
  dec->Update();
  vtkPolyData* res = dec->GetOutput();
  out->vertices_m.clear();
  out->indices.clear();
  for (vtkIdType i = 0; i < res->GetNumberOfPoints(); ++i) {
    double p[3];
    res->GetPoint(i, p);
    out->vertices_m.insert(out->vertices_m.end(), {float(p[0]), float(p[1]), float(p[2])});
  }
  vtkCellArray* cells = res->GetPolys();
  vtkNew<vtkIdList> ids;
  cells->InitTraversal();
  while (cells->GetNextCell(ids)) {
    if (ids->GetNumberOfIds() != 3) continue;
    for (int k = 0; k < 3; ++k) out->indices.push_back(std::uint32_t(ids->GetId(k)));
  }
  return true;
}

}  // namespace argraph::bench
