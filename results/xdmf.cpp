#include "results/xdmf.hpp"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "results/snapshot.hpp"

namespace colony::results {

namespace {

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

// A hyperslab of `dataset` (dims `dims`): start, count per dimension.
std::string slab(const std::string& file, const std::string& dataset, const std::vector<std::size_t>& dims,
                 const std::vector<std::size_t>& start, const std::vector<std::size_t>& count,
                 const std::string& number_type, int precision, std::vector<std::size_t> shape = {}) {
  auto join = [](const std::vector<std::size_t>& v) {
    std::ostringstream s;
    for (std::size_t k = 0; k < v.size(); ++k) s << (k ? " " : "") << v[k];
    return s.str();
  };
  std::vector<std::size_t> ones(dims.size(), 1);
  // The result's shape: by default the count without the frame dimension; a grid's node data
  // must have the grid's rank ((1, ny, nx) or (1, 1, n)), or the reader takes the last
  // dimension for components.
  if (shape.empty())
    for (std::size_t k = 1; k < count.size(); ++k) shape.push_back(count[k]);
  std::ostringstream o;
  o << "<DataItem ItemType=\"HyperSlab\" Dimensions=\"" << join(shape) << "\" Type=\"HyperSlab\">\n"
    << "  <DataItem Dimensions=\"3 " << dims.size() << "\" Format=\"XML\">" << join(start) << " " << join(ones) << " "
    << join(count) << "</DataItem>\n"
    << "  <DataItem Dimensions=\"" << join(dims) << "\" NumberType=\"" << number_type << "\" Precision=\"" << precision
    << "\" Format=\"HDF\">" << xml_escape(file) << ":" << dataset << "</DataItem>\n"
    << "</DataItem>\n";
  return o.str();
}

struct Array {
  std::string name, dataset, number_type;
  int precision;
};

}  // namespace

std::string xdmf_for(const std::string& h5_path, const std::string& h5_name) {
  const ResultFile rf(h5_path);
  const H5File& h = rf.file();
  const RunInfo& info = rf.info();
  std::ostringstream o;
  o << "<?xml version=\"1.0\" ?>\n"
       "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
       "<!-- The cells and the nutrient field of " << xml_escape(h5_name) << " (" << info.scene
    << "), for ParaView/VisIt: written by colony; the data stay in the HDF5 file. -->\n"
       "<Xdmf Version=\"2.0\">\n<Domain>\n";
  const int frames = rf.frames();
  if (info.dimension > 0 && frames > 0) {
    const std::string g = "/particles/cells/";
    const auto pos_dims = h.dims(g + "position/value");
    const std::size_t D = pos_dims.size() == 3 ? pos_dims[2] : 1;
    std::vector<Array> scalars = {{"length", g + "length/value", "Float", 8}, {"id", g + "id/value", "Int", 8},
                                  {"frozen", g + "frozen/value", "UChar", 1}};
    for (const char* extra : {"lineage", "nutrient", "growth_rate"}) {
      const std::string ds = g + extra + "/value";
      if (h.has(ds)) scalars.push_back({extra, ds, std::string(extra) == "lineage" ? "Int" : "Float", 8});
    }
    o << "<Grid Name=\"cells\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (int f = 0; f < frames; ++f) {
      const auto ids = h.int_frame(g + "id/value", static_cast<std::size_t>(f));
      std::size_t n = 0;
      while (n < ids.size() && ids[n] >= 0) ++n;
      const std::size_t fs = static_cast<std::size_t>(f);
      o << "<Grid Name=\"cells_" << f << "\" GridType=\"Uniform\">\n<Time Value=\"" << num(rf.times()[fs]) << "\"/>\n"
        << "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\" NodesPerElement=\"1\"/>\n";
      if (D == 1 && n < 2) {  // inline, as the orientation below
        const auto pos = h.frame(g + "position/value", fs);
        o << "<Geometry GeometryType=\"XY\">\n<DataItem Dimensions=\"" << n << " 2\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">";
        for (std::size_t i = 0; i < n; ++i) o << num(pos[i]) << " 0 ";
        o << "</DataItem>\n</Geometry>\n";
      } else if (D == 2) {
        o << "<Geometry GeometryType=\"XY\">\n"
          << slab(h5_name, g + "position/value", pos_dims, {fs, 0, 0}, {1, n, 2}, "Float", 8) << "</Geometry>\n";
      } else {
        // agents1d: points on the x axis (y = 0).
        o << "<Geometry GeometryType=\"XY\">\n<DataItem ItemType=\"Function\" Function=\"JOIN($0, ($0 - $0))\" Dimensions=\""
          << n << " 2\">\n"
          << slab(h5_name, g + "position/value", pos_dims, {fs, 0, 0}, {1, n, 1}, "Float", 8) << "</DataItem>\n</Geometry>\n";
      }
      if (D == 2 && n < 2) {
        // XdmfExpr cannot parse a function of one-element arrays: a frame of one cell gives
        // its orientation inline.
        const auto ori = h.frame(g + "orientation/value", fs);
        o << "<Attribute Name=\"orientation\" AttributeType=\"Vector\" Center=\"Node\">\n<DataItem Dimensions=\"" << n
          << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">";
        for (std::size_t i = 0; i < n; ++i) o << num(ori[2 * i]) << " " << num(ori[2 * i + 1]) << " 0 ";
        o << "</DataItem>\n</Attribute>\n";
      } else if (D == 2) {
        const auto od = h.dims(g + "orientation/value");
        o << "<Attribute Name=\"orientation\" AttributeType=\"Vector\" Center=\"Node\">\n"
             "<DataItem ItemType=\"Function\" Function=\"JOIN($0, $1, ($0 - $0))\" Dimensions=\""
          << n << " 3\">\n"
          << slab(h5_name, g + "orientation/value", od, {fs, 0, 0}, {1, n, 1}, "Float", 8)
          << slab(h5_name, g + "orientation/value", od, {fs, 0, 1}, {1, n, 1}, "Float", 8) << "</DataItem>\n</Attribute>\n";
      }
      for (const Array& a : scalars) {
        const auto dims = h.dims(a.dataset);
        o << "<Attribute Name=\"" << a.name << "\" AttributeType=\"Scalar\" Center=\"Node\">\n"
          << slab(h5_name, a.dataset, dims, {fs, 0}, {1, n}, a.number_type, a.precision) << "</Attribute>\n";
      }
      o << "</Grid>\n";
    }
    o << "</Grid>\n";
  }
  if (info.dimension == 2 && h.has("/fields/nutrient/value")) {
    const auto dims = h.dims("/fields/nutrient/value");
    const auto times = h.doubles("/fields/nutrient/time");
    const double sp = h.doubles("/fields/nutrient/spacing").at(0);
    o << "<Grid Name=\"nutrient\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (std::size_t f = 0; f < dims[0]; ++f) {
      const auto shape = h.int_frame("/fields/nutrient/shape/value", f);
      const auto origin = h.frame("/fields/nutrient/origin/value", f);
      const std::size_t ny = static_cast<std::size_t>(shape.at(0)), nx = static_cast<std::size_t>(shape.at(1));
      // Nodes at the cell centres of the field's grid, in the z = 0 plane; XDMF orders (z, y, x).
      o << "<Grid Name=\"nutrient_" << f << "\" GridType=\"Uniform\">\n<Time Value=\"" << num(times[f]) << "\"/>\n"
        << "<Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"1 " << ny << " " << nx << "\"/>\n"
        << "<Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n"
        << "<DataItem Dimensions=\"3\" Format=\"XML\">0 " << num(origin.at(1) + 0.5 * sp) << " " << num(origin.at(0) + 0.5 * sp)
        << "</DataItem>\n<DataItem Dimensions=\"3\" Format=\"XML\">1 " << num(sp) << " " << num(sp) << "</DataItem>\n</Geometry>\n"
        << "<Attribute Name=\"c\" AttributeType=\"Scalar\" Center=\"Node\">\n"
        << slab(h5_name, "/fields/nutrient/value", dims, {f, 0, 0}, {1, ny, nx}, "Float", 8, {1, ny, nx}) << "</Attribute>\n</Grid>\n";
    }
    o << "</Grid>\n";
  }
  if (info.dimension < 2 && h.has("/fields/c/value")) {
    const auto dims = h.dims("/fields/c/value");
    const auto times = h.doubles("/fields/c/time");
    const double sp = h.has("/fields/c/spacing") ? h.doubles("/fields/c/spacing").at(0) : h.double_attr("/fields/c", "spacing").at(0);
    std::vector<std::string> names;
    for (const char* n : {"c", "rho", "v", "p"})
      if (h.has(std::string("/fields/") + n + "/value")) names.push_back(n);
    o << "<Grid Name=\"fields\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (std::size_t f = 0; f < dims[0]; ++f) {
      o << "<Grid Name=\"fields_" << f << "\" GridType=\"Uniform\">\n<Time Value=\"" << num(times[f]) << "\"/>\n"
        << "<Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"1 1 " << dims[1] << "\"/>\n"
        << "<Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n<DataItem Dimensions=\"3\" Format=\"XML\">0 0 " << num(0.5 * sp)
        << "</DataItem>\n<DataItem Dimensions=\"3\" Format=\"XML\">1 1 " << num(sp) << "</DataItem>\n</Geometry>\n";
      for (const auto& n : names) {
        const auto nd = h.dims("/fields/" + n + "/value");
        o << "<Attribute Name=\"" << n << "\" AttributeType=\"Scalar\" Center=\"Node\">\n"
          << slab(h5_name, "/fields/" + n + "/value", nd, {f, 0}, {1, nd[1]}, "Float", 8, {1, 1, nd[1]}) << "</Attribute>\n";
      }
      o << "</Grid>\n";
    }
    o << "</Grid>\n";
  }
  o << "</Domain>\n</Xdmf>\n";
  return o.str();
}

void write_xdmf(const std::string& h5_path, const std::string& xmf_path, const std::string& h5_name) {
  const std::string text = xdmf_for(h5_path, h5_name);
  const std::string tmp = xmf_path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream o(tmp);
    o << text;
    o.flush();
    if (!o) {
      std::filesystem::remove(tmp);
      throw std::runtime_error("cannot write " + xmf_path);
    }
  }
  std::filesystem::rename(tmp, xmf_path);
}

}  // namespace colony::results
