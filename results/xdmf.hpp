// The XDMF sidecar (result.xmf) that lets ParaView, VisIt and VTK's XDMF readers open a result
// file without a plug-in. It holds no data, only a description of the HDF5 datasets:
//   cells:    a temporal collection, one grid per snapshot: the cells as points (XY; agents1d on
//             the x axis) holding only that frame's cells (the fill-value slots are left out),
//             with attributes orientation (a 3-vector, z = 0, for a glyph filter), length,
//             id, lineage, frozen, nutrient and growth_rate where the file has them;
//   nutrient: a temporal collection of the field on its grid (3DCoRectMesh, one node thick), each
//             frame with its own window;
//   fields:   1D scenes: c, rho (v, p) on a line of nodes.
// Each grid carries its time (h), so the reader's time control steps through the snapshots.
#pragma once

#include <string>

namespace colony::results {

// The XDMF text for result file `h5_path`; `h5_name` is how the XML refers to the HDF5 file
// (its name beside the sidecar, e.g. "result.h5").
std::string xdmf_for(const std::string& h5_path, const std::string& h5_name);

// Writes xmf_path atomically (temporary name, then rename).
void write_xdmf(const std::string& h5_path, const std::string& xmf_path, const std::string& h5_name);

}  // namespace colony::results
