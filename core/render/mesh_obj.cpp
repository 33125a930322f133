// Wavefront OBJ reading and writing, and grid meshes over height maps.
#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <fstream>
#include <string_view>
#include <unordered_map>
#include <utility>

#include "core/render/mesh_util.h"
#include "core/util/atomic_file.h"

namespace skin {

namespace mesh_detail {

// Every corner's indices are in range (a UV is required when `needUv`; a normal is optional).
void checkMesh(const Mesh& mesh, const char* what, bool needUv) {
  auto inRange = [](int i, std::size_t n) { return i >= 0 && static_cast<std::size_t>(i) < n; };
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (std::size_t k = 0; k < 3; ++k) {
      const Mesh::Corner& c = mesh.triangles[t][k];
      if (!inRange(c.position, mesh.positions.size()))
        fail(what, ": triangle ", t, " corner ", k, ": position index ", c.position,
             " out of range (", mesh.positions.size(), " positions)");
      if ((needUv || c.uv != -1) && !inRange(c.uv, mesh.uvs.size()))
        fail(what, ": triangle ", t, " corner ", k, ": UV index ", c.uv, " out of range (",
             mesh.uvs.size(), " UVs)");
      if (c.normal != -1 && !inRange(c.normal, mesh.normals.size()))
        fail(what, ": triangle ", t, " corner ", k, ": normal index ", c.normal, " out of range (",
             mesh.normals.size(), " normals)");
    }
  }
}

}  // namespace mesh_detail

namespace {

using mesh_detail::checkMesh;

bool isBlank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

// Splits on blanks; the views point into `line`.
void splitBlanks(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isBlank(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !isBlank(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
}

// Errors while reading name the file and the line: "mesh.obj:12: ...".
class ObjReader {
 public:
  explicit ObjReader(std::string file) : file_(std::move(file)) {}
  void setLine(std::size_t line) { line_ = line; }
  std::size_t line() const { return line_; }

  template <class... Parts>
  [[noreturn]] void error(const Parts&... parts) const {
    fail(file_, ":", line_, ": ", parts...);
  }

  double number(std::string_view token, std::string_view statement) const {
    double v = 0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || ptr != token.data() + token.size())
      error("malformed number '", token, "' in a '", statement, "' statement");
    if (!std::isfinite(v)) error("number '", token, "' in a '", statement, "' is not finite");
    return v;
  }

  // A 1-based or negative (relative) OBJ index into a list of `count` entries; 0-based result.
  int index(std::string_view token, std::size_t count, const char* kind, const char* kinds,
            std::size_t corner) const {
    long long v = 0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (token.empty() || ec != std::errc() || ptr != token.data() + token.size())
      error("face corner ", corner, ": malformed ", kind, " index '", token, "'");
    const auto n = static_cast<long long>(count);
    const long long resolved = v > 0 ? v - 1 : n + v;  // -1 is the last one defined so far
    if (v == 0 || resolved < 0 || resolved >= n)
      error("face corner ", corner, ": ", kind, " index ", v, " out of range (", count, " ",
            count == 1 ? kind : kinds, " defined so far)");
    return static_cast<int>(resolved);
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
  std::size_t line_ = 0;
};

std::uint64_t edgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

// Zero area up to rounding: the cross product is negligible against the edge lengths.
bool degenerate(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  return e1.cross(e2).norm() <= 1e-12 * e1.norm() * e2.norm();
}

// Area-weighted vertex normals (the cross product's length is twice the area); every corner
// then uses its position's normal.
void computeVertexNormals(Mesh& mesh) {
  std::vector<Eigen::Vector3d> sum(mesh.positions.size(), Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.positions[static_cast<std::size_t>(t[0].position)];
    const Eigen::Vector3d& b = mesh.positions[static_cast<std::size_t>(t[1].position)];
    const Eigen::Vector3d& c = mesh.positions[static_cast<std::size_t>(t[2].position)];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    for (const auto& corner : t) sum[static_cast<std::size_t>(corner.position)] += n;
  }
  mesh.normals.resize(sum.size());
  for (std::size_t i = 0; i < sum.size(); ++i) {
    const double len = sum[i].norm();
    // Unused positions (or opposite faces that cancel) still get a unit vector.
    mesh.normals[i] = len > 0 ? Eigen::Vector3d(sum[i] / len) : Eigen::Vector3d::UnitZ();
  }
  for (auto& t : mesh.triangles)
    for (auto& corner : t) corner.normal = corner.position;
}

void appendNumber(std::string& out, double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest exact round trip
  out.append(buf, r.ptr);
}

}  // namespace

Mesh loadObj(const std::filesystem::path& path, double unitMm) {
  const std::string name = path.string();
  if (!(unitMm > 0) || !std::isfinite(unitMm))
    fail(name, ": the unit must be a positive number of mm, got ", unitMm);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(name, ": no such file");
  if (std::filesystem::is_directory(path, ec)) fail(name, ": is a folder, not an OBJ file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(name, ": cannot open for reading");

  ObjReader r(name);
  Mesh mesh;
  std::vector<Eigen::Vector3d> fileNormals;
  std::unordered_map<std::uint64_t, int> edgeUse;
  std::vector<std::string_view> tokens;
  std::vector<Mesh::Corner> polygon;
  bool everyCornerHasNormal = true;
  std::size_t degenerateCount = 0;
  std::string line;
  std::size_t lineNo = 0;

  while (std::getline(in, line)) {
    r.setLine(++lineNo);
    std::string_view text(line);
    if (const std::size_t hash = text.find('#'); hash != std::string_view::npos)
      text = text.substr(0, hash);
    splitBlanks(text, tokens);
    if (tokens.empty()) continue;
    const std::string_view key = tokens[0];

    if (key == "v" || key == "vn") {
      if (tokens.size() < 4) r.error("a '", key, "' statement needs 3 numbers");
      const Eigen::Vector3d p(r.number(tokens[1], key), r.number(tokens[2], key),
                              r.number(tokens[3], key));
      if (key == "v") {
        mesh.positions.push_back(p * unitMm);
      } else {
        fileNormals.push_back(p);
      }
    } else if (key == "vt") {
      // v is optional in OBJ (default 0); w is ignored.
      if (tokens.size() < 2) r.error("a 'vt' statement needs at least 1 number");
      const double u = r.number(tokens[1], key);
      const double v = tokens.size() > 2 ? r.number(tokens[2], key) : 0.0;
      mesh.uvs.emplace_back(u, v);
    } else if (key == "f") {
      if (tokens.size() < 4) r.error("a face needs at least 3 corners, got ", tokens.size() - 1);
      polygon.clear();
      for (std::size_t k = 1; k < tokens.size(); ++k) {
        const std::string_view corner = tokens[k];
        const std::size_t s1 = corner.find('/');
        const std::size_t s2 = s1 == std::string_view::npos ? s1 : corner.find('/', s1 + 1);
        if (s2 != std::string_view::npos && corner.find('/', s2 + 1) != std::string_view::npos)
          r.error("face corner ", k, ": malformed corner '", corner, "'");
        // v, v/vt, v//vn or v/vt/vn.
        std::string_view uvPart;
        if (s1 != std::string_view::npos)
          uvPart = s2 == std::string_view::npos ? corner.substr(s1 + 1)
                                                : corner.substr(s1 + 1, s2 - s1 - 1);
        Mesh::Corner c;
        c.position = r.index(corner.substr(0, s1), mesh.positions.size(), "vertex", "vertices", k);
        if (uvPart.empty())
          r.error("face corner ", k, " has no UV (missing UVs); the renderer needs UV coordinates");
        c.uv = r.index(uvPart, mesh.uvs.size(), "texture coordinate", "texture coordinates", k);
        if (s2 != std::string_view::npos) {
          c.normal = r.index(corner.substr(s2 + 1), fileNormals.size(), "normal", "normals", k);
        } else {
          everyCornerHasNormal = false;
        }
        polygon.push_back(c);
      }
      // Fan triangulation; triangles without area carry no surface and are dropped.
      for (std::size_t k = 1; k + 1 < polygon.size(); ++k) {
        const std::array<Mesh::Corner, 3> t = {polygon[0], polygon[k], polygon[k + 1]};
        const int a = t[0].position, b = t[1].position, c = t[2].position;
        if (a == b || b == c || a == c ||
            degenerate(mesh.positions[static_cast<std::size_t>(a)],
                       mesh.positions[static_cast<std::size_t>(b)],
                       mesh.positions[static_cast<std::size_t>(c)])) {
          ++degenerateCount;
          continue;
        }
        for (const auto& [p, q] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}})
          if (++edgeUse[edgeKey(p, q)] > 2)
            r.error("non-manifold mesh: the edge between vertices ", std::min(p, q) + 1, " and ",
                    std::max(p, q) + 1, " is shared by more than two triangles");
        mesh.triangles.push_back(t);
      }
    }
    // Other statements (o, g, s, usemtl, mtllib, l, p, ...) carry nothing the renderer uses.
  }
  if (in.bad()) fail(name, ": read error");
  if (mesh.triangles.empty()) {
    if (degenerateCount > 0)
      fail(name, ": no usable faces (all ", degenerateCount, " triangles have zero area)");
    fail(name, ": no faces");
  }

  // The file's normals are used only when every corner names one (a partial set would mix
  // smoothing groups with computed normals).
  bool useFileNormals = everyCornerHasNormal && !fileNormals.empty();
  if (useFileNormals) {
    for (const auto& t : mesh.triangles)
      for (const auto& c : t)
        if (!(fileNormals[static_cast<std::size_t>(c.normal)].norm() > 0)) useFileNormals = false;
  }
  if (useFileNormals) {
    mesh.normals.resize(fileNormals.size());
    for (std::size_t i = 0; i < fileNormals.size(); ++i) {
      const double len = fileNormals[i].norm();
      mesh.normals[i] = len > 0 ? Eigen::Vector3d(fileNormals[i] / len) : Eigen::Vector3d::UnitZ();
    }
  } else {
    computeVertexNormals(mesh);
  }
  return mesh;
}

void writeObj(const std::filesystem::path& path, const Mesh& mesh) {
  const std::string name = path.string();
  checkMesh(mesh, name.c_str(), false);
  auto checkFinite = [&](const auto& list, const char* what) {
    for (std::size_t i = 0; i < list.size(); ++i)
      if (!list[i].allFinite()) fail(name, ": ", what, " ", i + 1, " is not finite");
  };
  checkFinite(mesh.positions, "vertex");
  checkFinite(mesh.uvs, "texture coordinate");
  checkFinite(mesh.normals, "normal");

  std::string out = "# skinstudio mesh (mm)\n";
  out.reserve(out.size() + 40 * (mesh.positions.size() + mesh.normals.size()) +
              30 * mesh.uvs.size() + 40 * mesh.triangles.size());
  auto statement = [&](const char* key, const auto& v) {
    out += key;
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      out += ' ';
      appendNumber(out, v[i]);
    }
    out += '\n';
  };
  for (const auto& p : mesh.positions) statement("v", p);
  for (const auto& t : mesh.uvs) statement("vt", t);
  for (const auto& n : mesh.normals) statement("vn", n);
  for (const auto& t : mesh.triangles) {
    out += 'f';
    for (const auto& c : t) {
      out += ' ';
      out += std::to_string(c.position + 1);
      if (c.uv >= 0 || c.normal >= 0) out += '/';
      if (c.uv >= 0) out += std::to_string(c.uv + 1);
      if (c.normal >= 0) out += '/' + std::to_string(c.normal + 1);
    }
    out += '\n';
  }
  writeFileAtomic(path, out);
}

Mesh meshFromHeightMap(const std::vector<float>& heightMm, int width, int height, double pitchMm) {
  if (width < 2 || height < 2)
    fail("meshFromHeightMap: a height map needs at least 2 x 2 pixels, got ", width, " x ", height);
  const auto w = static_cast<std::size_t>(width), h = static_cast<std::size_t>(height);
  if (w * h > static_cast<std::size_t>(INT_MAX))
    fail("meshFromHeightMap: ", width, " x ", height, " pixels are too many for one mesh");
  if (heightMm.size() != w * h)
    fail("meshFromHeightMap: ", heightMm.size(), " heights for ", width, " x ", height, " pixels");
  if (!(pitchMm > 0) || !std::isfinite(pitchMm))
    fail("meshFromHeightMap: the pixel pitch must be a positive number of mm, got ", pitchMm);

  Mesh mesh;
  mesh.positions.resize(w * h);
  mesh.uvs.resize(w * h);
  mesh.normals.resize(w * h);
  auto at = [&](std::size_t x, std::size_t y) { return static_cast<double>(heightMm[y * w + x]); };
  for (std::size_t y = 0; y < h; ++y) {
    for (std::size_t x = 0; x < w; ++x) {
      const double z = at(x, y);
      if (!std::isfinite(z))
        fail("meshFromHeightMap: the height at pixel (", x, ", ", y, ") is not finite");
      const std::size_t i = y * w + x;
      const auto fx = static_cast<double>(x), fy = static_cast<double>(y);
      mesh.positions[i] = {fx * pitchMm, -fy * pitchMm, z};
      mesh.uvs[i] = {(fx + 0.5) / static_cast<double>(w),
                     1.0 - (fy + 0.5) / static_cast<double>(h)};
      // Central differences (one-sided at the border); image rows run along -y in 3D.
      const std::size_t xl = x > 0 ? x - 1 : x, xr = x + 1 < w ? x + 1 : x;
      const std::size_t yu = y > 0 ? y - 1 : y, yd = y + 1 < h ? y + 1 : y;
      const double dzdx = (at(xr, y) - at(xl, y)) / (static_cast<double>(xr - xl) * pitchMm);
      const double dzdRow = (at(x, yd) - at(x, yu)) / (static_cast<double>(yd - yu) * pitchMm);
      mesh.normals[i] = Eigen::Vector3d(-dzdx, dzdRow, 1.0).normalized();
    }
  }
  mesh.triangles.reserve(2 * (w - 1) * (h - 1));
  auto corner = [&](std::size_t x, std::size_t y) {
    const int i = static_cast<int>(y * w + x);
    return Mesh::Corner{i, i, i};
  };
  for (std::size_t y = 0; y + 1 < h; ++y) {
    for (std::size_t x = 0; x + 1 < w; ++x) {
      // a b / c d in image order; (a, c, b) and (b, c, d) are counter-clockwise from +z.
      const Mesh::Corner a = corner(x, y), b = corner(x + 1, y), c = corner(x, y + 1),
                         d = corner(x + 1, y + 1);
      mesh.triangles.push_back({a, c, b});
      mesh.triangles.push_back({b, c, d});
    }
  }
  return mesh;
}

}  // namespace skin
