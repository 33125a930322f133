#include "core/render/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <fstream>
#include <limits>
#include <string_view>
#include <unordered_map>
#include <utility>

#include "core/util/atomic_file.h"
#include "core/util/error.h"

namespace skin {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

// ---------------------------------------------------------------------------------------------
// OBJ parsing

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

// ---------------------------------------------------------------------------------------------
// Shared checks and helpers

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

const Eigen::Vector3d& positionOf(const Mesh& mesh, const Mesh::Corner& c) {
  return mesh.positions[static_cast<std::size_t>(c.position)];
}

// The corner's normal, or the face normal where the corner has none.
Eigen::Vector3d normalOf(const Mesh& mesh, const Mesh::Corner& c, const Eigen::Vector3d& face) {
  return c.normal >= 0 ? mesh.normals[static_cast<std::size_t>(c.normal)] : face;
}

Eigen::Vector3d faceNormal(const Mesh& mesh, const std::array<Mesh::Corner, 3>& t) {
  const Eigen::Vector3d n = (positionOf(mesh, t[1]) - positionOf(mesh, t[0]))
                                .cross(positionOf(mesh, t[2]) - positionOf(mesh, t[0]));
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitZ();
}

void appendNumber(std::string& out, double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest exact round trip
  out.append(buf, r.ptr);
}

void checkRasterSize(int width, int height, const char* what) {
  if (width < 1 || height < 1 || width > 65536 || height > 65536)
    fail(what, ": size ", width, " x ", height, " must be between 1 and 65536 on each side");
}

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// ---------------------------------------------------------------------------------------------
// Scan conversion shared by the texture-space bake and the view rasteriser

// A triangle in raster units (pixel/texel; centres at +0.5, row 0 at the top).
struct RasterTriangle {
  std::array<Eigen::Vector2d, 3> p;
  double invArea2 = 0;  // 1 / (twice the signed area)
  double pad = 0;       // how far beyond its edges the barycentric epsilon accepts a centre
  int rowLo = 0, rowHi = -1;
};

// Centres on a shared edge must not fall through the crack between two triangles.
constexpr double kBaryEpsilon = 1e-7;
constexpr int kRowsPerBlock = 8;

// False for triangles without area or wholly off the raster.
bool setUpRasterTriangle(RasterTriangle& t, int width, int height) {
  const double area2 = cross2(t.p[1] - t.p[0], t.p[2] - t.p[0]);
  if (!std::isfinite(area2) || std::abs(area2) < 1e-12) return false;
  t.invArea2 = 1.0 / area2;
  double loX = kInf, hiX = -kInf, loY = kInf, hiY = -kInf;
  for (const auto& q : t.p) {
    loX = std::min(loX, q.x()), hiX = std::max(hiX, q.x());
    loY = std::min(loY, q.y()), hiY = std::max(hiY, q.y());
  }
  t.pad = 2 * kBaryEpsilon * std::max(hiX - loX, hiY - loY) + 1e-9;
  if (hiX + t.pad < 0.5 || loX - t.pad > width - 0.5) return false;
  if (hiY + t.pad < 0.5 || loY - t.pad > height - 0.5) return false;
  // Clamped before the cast: far-off vertices must not overflow an int.
  const double rowLo = std::ceil(loY - 0.5 - t.pad), rowHi = std::floor(hiY - 0.5 + t.pad);
  t.rowLo = static_cast<int>(std::clamp(rowLo, 0.0, static_cast<double>(height - 1)));
  t.rowHi = static_cast<int>(std::clamp(rowHi, 0.0, static_cast<double>(height - 1)));
  return t.rowLo <= t.rowHi;
}

// Calls visit(triangle, pixel, b0, b1, b2) for every pixel centre each triangle covers. Rows
// are independent (parallel over blocks of rows, each block scanning only the triangles that
// reach it), and within a pixel the triangles come in list order: deterministic.
template <class Visit>
void scanTriangles(const std::vector<RasterTriangle>& tris, int width, int height,
                   const JobContext& ctx, Visit visit) {
  const auto blocks = static_cast<std::size_t>((height + kRowsPerBlock - 1) / kRowsPerBlock);
  std::vector<std::size_t> start(blocks + 1, 0);
  for (const auto& t : tris)
    for (int b = t.rowLo / kRowsPerBlock; b <= t.rowHi / kRowsPerBlock; ++b)
      ++start[static_cast<std::size_t>(b) + 1];
  for (std::size_t b = 0; b < blocks; ++b) start[b + 1] += start[b];
  std::vector<std::size_t> cursor(start.begin(), start.end() - 1), list(start.back());
  for (std::size_t i = 0; i < tris.size(); ++i)
    for (int b = tris[i].rowLo / kRowsPerBlock; b <= tris[i].rowHi / kRowsPerBlock; ++b)
      list[cursor[static_cast<std::size_t>(b)]++] = i;

  parallelFor(
      blocks,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t b = begin; b < end; ++b) {
          const int y0 = static_cast<int>(b) * kRowsPerBlock;
          const int y1 = std::min(height, y0 + kRowsPerBlock);
          for (int y = y0; y < y1; ++y) {
            const double cy = y + 0.5;
            for (std::size_t k = start[b]; k < start[b + 1]; ++k) {
              const RasterTriangle& t = tris[list[k]];
              if (y < t.rowLo || y > t.rowHi) continue;
              // The span of this row inside the triangle: where the centre line meets its edges.
              double lo = kInf, hi = -kInf;
              for (int e = 0; e < 3; ++e) {
                const Eigen::Vector2d& a = t.p[static_cast<std::size_t>(e)];
                const Eigen::Vector2d& c = t.p[static_cast<std::size_t>((e + 1) % 3)];
                if (cy < std::min(a.y(), c.y()) - t.pad || cy > std::max(a.y(), c.y()) + t.pad)
                  continue;
                const double dy = c.y() - a.y();
                if (std::abs(dy) > 1e-12) {
                  const double s = std::clamp((cy - a.y()) / dy, 0.0, 1.0);
                  const double x = a.x() + s * (c.x() - a.x());
                  lo = std::min(lo, x), hi = std::max(hi, x);
                } else {
                  lo = std::min({lo, a.x(), c.x()}), hi = std::max({hi, a.x(), c.x()});
                }
              }
              if (lo > hi) continue;
              const double x0 =
                  std::clamp(std::ceil(lo - 0.5 - t.pad), 0.0, static_cast<double>(width));
              const double x1 = std::clamp(std::floor(hi - 0.5 + t.pad), -1.0, width - 1.0);
              for (int x = static_cast<int>(x0); x <= static_cast<int>(x1); ++x) {
                const Eigen::Vector2d q(x + 0.5, cy);
                double b0 = cross2(t.p[1] - q, t.p[2] - q) * t.invArea2;
                double b1 = cross2(t.p[2] - q, t.p[0] - q) * t.invArea2;
                double b2 = 1.0 - b0 - b1;
                if (b0 < -kBaryEpsilon || b1 < -kBaryEpsilon || b2 < -kBaryEpsilon) continue;
                // Centres just outside an edge are taken as on it: no extrapolation.
                b0 = std::max(b0, 0.0), b1 = std::max(b1, 0.0), b2 = std::max(b2, 0.0);
                const double sum = b0 + b1 + b2;
                const std::size_t pixel =
                    static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                    static_cast<std::size_t>(x);
                visit(list[k], pixel, b0 / sum, b1 / sum, b2 / sum);
              }
            }
          }
        }
      },
      ctx, 1);
}

}  // namespace

// -----------------------------------------------------------------------------------------------
// OBJ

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

// -----------------------------------------------------------------------------------------------
// Height map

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

// -----------------------------------------------------------------------------------------------
// Texture-space bake

TextureBake bakeTextureSpace(const Mesh& mesh, int width, int height, const JobContext& ctx) {
  checkRasterSize(width, height, "bakeTextureSpace");
  checkMesh(mesh, "bakeTextureSpace", true);

  struct Source {
    std::array<Eigen::Vector3d, 3> position, normal;
    Eigen::Vector3d face;
    double texelMm = 0;
  };
  std::vector<RasterTriangle> raster;
  std::vector<Source> sources;
  raster.reserve(mesh.triangles.size());
  sources.reserve(mesh.triangles.size());
  const double w = width, h = height;
  for (const auto& t : mesh.triangles) {
    RasterTriangle r;
    for (std::size_t k = 0; k < 3; ++k) {
      const Eigen::Vector2d& uv = mesh.uvs[static_cast<std::size_t>(t[k].uv)];
      r.p[k] = {uv.x() * w, (1.0 - uv.y()) * h};
    }
    if (!setUpRasterTriangle(r, width, height)) continue;
    Source s;
    s.face = faceNormal(mesh, t);
    for (std::size_t k = 0; k < 3; ++k) {
      s.position[k] = positionOf(mesh, t[k]);
      s.normal[k] = normalOf(mesh, t[k], s.face);
    }
    const double area3d =
        0.5 * (s.position[1] - s.position[0]).cross(s.position[2] - s.position[0]).norm();
    s.texelMm = std::sqrt(area3d * std::abs(r.invArea2) * 2.0);  // invArea2 = 1 / (2 · UV area)
    raster.push_back(r);
    sources.push_back(s);
  }

  TextureBake bake;
  bake.width = width;
  bake.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  bake.position.assign(n, Eigen::Vector3f::Zero());
  bake.normal.assign(n, Eigen::Vector3f::Zero());
  bake.texelMm.assign(n, 0.0f);
  bake.covered.assign(n, 0);
  // A later triangle overwrites an earlier one on overlapping UVs.
  scanTriangles(raster, width, height, ctx,
                [&](std::size_t tri, std::size_t pixel, double b0, double b1, double b2) {
                  const Source& s = sources[tri];
                  const Eigen::Vector3d p =
                      b0 * s.position[0] + b1 * s.position[1] + b2 * s.position[2];
                  Eigen::Vector3d nrm = b0 * s.normal[0] + b1 * s.normal[1] + b2 * s.normal[2];
                  const double len = nrm.norm();
                  nrm = len > 1e-12 ? Eigen::Vector3d(nrm / len) : s.face;
                  bake.position[pixel] = p.cast<float>();
                  bake.normal[pixel] = nrm.cast<float>();
                  bake.texelMm[pixel] = static_cast<float>(s.texelMm);
                  bake.covered[pixel] = 1;
                });
  return bake;
}

// -----------------------------------------------------------------------------------------------
// Camera view

ViewCamera frameMesh(const Mesh& mesh, double yawDeg, double pitchDeg, int width, int height,
                     double fovYDeg) {
  checkRasterSize(width, height, "frameMesh");
  if (mesh.positions.empty()) fail("frameMesh: the mesh has no vertices");
  if (!std::isfinite(yawDeg) || !std::isfinite(pitchDeg))
    fail("frameMesh: yaw and pitch must be finite, got ", yawDeg, " and ", pitchDeg);
  if (!(fovYDeg >= 0 && fovYDeg < 180))
    fail("frameMesh: the vertical field of view must be in [0, 180) degrees, got ", fovYDeg);
  Eigen::Vector3d lo = mesh.positions[0], hi = mesh.positions[0];
  for (const auto& p : mesh.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  double radius = 0.5 * (hi - lo).norm();
  if (!(radius > 0)) radius = 1.0;  // a single point: any finite view

  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(pitchDeg * kPi / 180, Eigen::Vector3d::UnitX()).toRotationMatrix() *
      Eigen::AngleAxisd(yawDeg * kPi / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d direction = rotation * Eigen::Vector3d::UnitZ();
  const double aspect = static_cast<double>(width) / static_cast<double>(height);

  ViewCamera cam;
  cam.width = width;
  cam.height = height;
  cam.fovYDeg = fovYDeg;
  cam.target = centre;
  cam.up = rotation * Eigen::Vector3d::UnitY();  // Ry leaves +y alone: the pitch alone
  // The view that shows the sphere's diameter along the narrower image side.
  cam.orthoHeightMm = 2 * radius * std::max(1.0, 1.0 / aspect);
  double distance = 0;
  if (fovYDeg > 0) {
    const double halfY = 0.5 * fovYDeg * kPi / 180;
    const double halfX = std::atan(std::tan(halfY) * aspect);
    distance = radius / std::sin(std::min(halfY, halfX));
  } else {
    distance = 4 * radius;  // orthographic: anywhere outside the sphere
  }
  cam.eye = centre + distance * direction;
  return cam;
}

ViewRaster rasterizeView(const Mesh& mesh, const ViewCamera& camera, const JobContext& ctx) {
  checkRasterSize(camera.width, camera.height, "rasterizeView");
  checkMesh(mesh, "rasterizeView", true);
  const bool perspective = camera.fovYDeg > 0;
  if (!(camera.fovYDeg >= 0 && camera.fovYDeg < 180))
    fail("rasterizeView: the vertical field of view must be in [0, 180) degrees, got ",
         camera.fovYDeg);
  if (!perspective && !(camera.orthoHeightMm > 0 && std::isfinite(camera.orthoHeightMm)))
    fail("rasterizeView: an orthographic camera needs a positive height, got ",
         camera.orthoHeightMm, " mm");
  if (!camera.eye.allFinite() || !camera.target.allFinite() || !camera.up.allFinite())
    fail("rasterizeView: the camera's eye, target and up must be finite");
  const Eigen::Vector3d toTarget = camera.target - camera.eye;
  if (!(toTarget.norm() > 0)) fail("rasterizeView: the camera's eye and target coincide");
  const Eigen::Vector3d forward = toTarget.normalized();
  const Eigen::Vector3d sideRaw = forward.cross(camera.up);
  if (!(sideRaw.norm() > 1e-12 * camera.up.norm()) || !(camera.up.norm() > 0))
    fail("rasterizeView: the camera's up vector is zero or along the view direction");
  const Eigen::Vector3d right = sideRaw.normalized();
  const Eigen::Vector3d upV = right.cross(forward);

  const int width = camera.width, height = camera.height;
  const double cx = 0.5 * width, cy = 0.5 * height;
  const double focal = perspective ? cy / std::tan(0.5 * camera.fovYDeg * kPi / 180) : 0.0;
  const double orthoScale = perspective ? 0.0 : height / camera.orthoHeightMm;
  // Points closer than this (or behind the eye) are clipped away.
  constexpr double kNearMm = 1e-3;

  struct Vertex {
    Eigen::Vector3d view;  // right, up, depth
    Eigen::Vector3d position, normal;
    Eigen::Vector2d uv;
  };
  struct Source {
    std::array<Vertex, 3> v;
    Eigen::Vector3d face;
  };
  auto lerp = [](const Vertex& a, const Vertex& b, double s) {
    return Vertex{a.view + s * (b.view - a.view), a.position + s * (b.position - a.position),
                  a.normal + s * (b.normal - a.normal), a.uv + s * (b.uv - a.uv)};
  };
  auto project = [&](const Eigen::Vector3d& v) -> Eigen::Vector2d {
    if (perspective) return {cx + focal * v.x() / v.z(), cy - focal * v.y() / v.z()};
    return {cx + orthoScale * v.x(), cy - orthoScale * v.y()};
  };

  std::vector<RasterTriangle> raster;
  std::vector<Source> sources;
  raster.reserve(mesh.triangles.size());
  sources.reserve(mesh.triangles.size());
  std::vector<Vertex> clipped;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d face = faceNormal(mesh, t);
    std::array<Vertex, 3> in;
    for (std::size_t k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = positionOf(mesh, t[k]);
      const Eigen::Vector3d q = p - camera.eye;
      in[k] = {{q.dot(right), q.dot(upV), q.dot(forward)},
               p,
               normalOf(mesh, t[k], face),
               mesh.uvs[static_cast<std::size_t>(t[k].uv)]};
    }
    // Near-plane clipping (Sutherland-Hodgman against depth >= near): up to a quad, which is
    // fanned. Attributes are affine on the triangle in 3D, so the lerp is exact.
    clipped.clear();
    for (std::size_t k = 0; k < 3; ++k) {
      const Vertex& a = in[k];
      const Vertex& b = in[(k + 1) % 3];
      const bool aIn = a.view.z() >= kNearMm, bIn = b.view.z() >= kNearMm;
      if (aIn) clipped.push_back(a);
      if (aIn != bIn)
        clipped.push_back(lerp(a, b, (kNearMm - a.view.z()) / (b.view.z() - a.view.z())));
    }
    for (std::size_t k = 1; k + 1 < clipped.size(); ++k) {
      Source s{{clipped[0], clipped[k], clipped[k + 1]}, face};
      RasterTriangle r;
      for (std::size_t j = 0; j < 3; ++j) r.p[j] = project(s.v[j].view);
      if (!setUpRasterTriangle(r, width, height)) continue;
      raster.push_back(r);
      sources.push_back(s);
    }
  }

  ViewRaster out;
  out.width = width;
  out.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  out.uv.assign(n, Eigen::Vector2f::Zero());
  out.position.assign(n, Eigen::Vector3f::Zero());
  out.normal.assign(n, Eigen::Vector3f::Zero());
  out.covered.assign(n, 0);
  std::vector<double> depth(n, kInf);
  scanTriangles(raster, width, height, ctx,
                [&](std::size_t tri, std::size_t pixel, double b0, double b1, double b2) {
                  const Source& s = sources[tri];
                  // Perspective-correct weights: screen barycentrics over depth.
                  std::array<double, 3> wgt = {b0, b1, b2};
                  double z = 0;
                  if (perspective) {
                    double sum = 0;
                    for (std::size_t k = 0; k < 3; ++k) sum += wgt[k] /= s.v[k].view.z();
                    for (auto& x : wgt) x /= sum;
                  }
                  for (std::size_t k = 0; k < 3; ++k) z += wgt[k] * s.v[k].view.z();
                  if (!(z < depth[pixel])) return;  // ties keep the earlier triangle
                  depth[pixel] = z;
                  Eigen::Vector3d p = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero();
                  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
                  for (std::size_t k = 0; k < 3; ++k) {
                    p += wgt[k] * s.v[k].position;
                    nrm += wgt[k] * s.v[k].normal;
                    uv += wgt[k] * s.v[k].uv;
                  }
                  const double len = nrm.norm();
                  nrm = len > 1e-12 ? Eigen::Vector3d(nrm / len) : s.face;
                  // Open meshes are seen from both sides: the normal faces the viewer.
                  const Eigen::Vector3d toViewer =
                      perspective ? Eigen::Vector3d(camera.eye - p) : Eigen::Vector3d(-forward);
                  if (nrm.dot(toViewer) < 0) nrm = -nrm;
                  out.uv[pixel] = uv.cast<float>();
                  out.position[pixel] = p.cast<float>();
                  out.normal[pixel] = nrm.cast<float>();
                  out.covered[pixel] = 1;
                });
  return out;
}

// -----------------------------------------------------------------------------------------------
// BVH

MeshBvh::MeshBvh(const Mesh& mesh) {
  checkMesh(mesh, "MeshBvh", false);
  triangles_.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    triangles_.push_back({positionOf(mesh, t[0]), positionOf(mesh, t[1]), positionOf(mesh, t[2])});
  const std::size_t count = triangles_.size();
  if (count == 0) return;
  if (count > static_cast<std::size_t>(INT_MAX)) fail("MeshBvh: too many triangles");
  std::vector<Eigen::Vector3d> centroid(count);
  order_.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    centroid[i] = (triangles_[i][0] + triangles_[i][1] + triangles_[i][2]) / 3.0;
    order_[i] = static_cast<int>(i);
  }

  nodes_.reserve(2 * (count / 2 + 1));
  Node root;
  root.count = static_cast<int>(count);
  nodes_.push_back(root);
  std::vector<int> pending = {0};
  while (!pending.empty()) {
    const auto index = static_cast<std::size_t>(pending.back());
    pending.pop_back();
    const auto first = static_cast<std::size_t>(nodes_[index].first);
    const auto n = static_cast<std::size_t>(nodes_[index].count);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = Eigen::Vector3d::Constant(-kInf);
    Eigen::Vector3d clo = lo, chi = hi;
    for (std::size_t i = first; i < first + n; ++i) {
      const auto t = static_cast<std::size_t>(order_[i]);
      for (const auto& p : triangles_[t]) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
      clo = clo.cwiseMin(centroid[t]), chi = chi.cwiseMax(centroid[t]);
    }
    // A hair of padding so that rounding in the slab test cannot miss a face on the boundary.
    const double pad = 1e-9 * (hi - lo).norm() + 1e-12;
    nodes_[index].lo = (lo.array() - pad).matrix();
    nodes_[index].hi = (hi.array() + pad).matrix();
    if (n <= 4) continue;  // leaf

    Eigen::Index axis = 0;
    (chi - clo).maxCoeff(&axis);
    const std::size_t half = n / 2;
    const auto begin = order_.begin() + static_cast<std::ptrdiff_t>(first);
    std::nth_element(begin, begin + static_cast<std::ptrdiff_t>(half),
                     begin + static_cast<std::ptrdiff_t>(n), [&](int a, int b) {
                       const double ca = centroid[static_cast<std::size_t>(a)][axis];
                       const double cb = centroid[static_cast<std::size_t>(b)][axis];
                       return ca < cb || (ca == cb && a < b);  // a strict total order
                     });
    Node left, right;
    left.first = static_cast<int>(first);
    left.count = static_cast<int>(half);
    right.first = static_cast<int>(first + half);
    right.count = static_cast<int>(n - half);
    const int leftIndex = static_cast<int>(nodes_.size());
    nodes_.push_back(left);
    nodes_.push_back(right);
    nodes_[index].left = leftIndex;
    nodes_[index].right = leftIndex + 1;
    nodes_[index].count = 0;
    pending.push_back(leftIndex);
    pending.push_back(leftIndex + 1);
  }
}

bool MeshBvh::occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                       double maxDistanceMm, double epsilonMm) const {
  const double length = direction.norm();
  if (!(length > 0) || !std::isfinite(length) || !origin.allFinite())
    fail("MeshBvh::occluded: the ray needs a finite origin and a non-zero finite direction");
  if (nodes_.empty() || !(maxDistanceMm > epsilonMm)) return false;
  const Eigen::Vector3d d = direction / length;  // distances are along a unit direction
  const Eigen::Vector3d inv = d.cwiseInverse();  // ±inf on axis-parallel components

  auto hitsBox = [&](const Node& node) {
    double t0 = epsilonMm, t1 = maxDistanceMm;
    for (Eigen::Index a = 0; a < 3; ++a) {
      double tn = (node.lo[a] - origin[a]) * inv[a], tf = (node.hi[a] - origin[a]) * inv[a];
      if (tn > tf) std::swap(tn, tf);
      // NaN (origin on a slab of an axis-parallel ray) leaves the interval as it is.
      if (tn > t0) t0 = tn;
      if (tf < t1) t1 = tf;
      if (t0 > t1) return false;
    }
    return true;
  };
  // Möller-Trumbore, both sides (open meshes have no inside).
  auto hitsTriangle = [&](const std::array<Eigen::Vector3d, 3>& tri) {
    const Eigen::Vector3d e1 = tri[1] - tri[0], e2 = tri[2] - tri[0];
    const Eigen::Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (!(std::abs(det) > 1e-15 * e1.norm() * e2.norm())) return false;  // parallel or no area
    const double invDet = 1.0 / det;
    const Eigen::Vector3d s = origin - tri[0];
    const double u = s.dot(p) * invDet;
    if (u < 0 || u > 1) return false;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) * invDet;
    if (v < 0 || u + v > 1) return false;
    const double t = e2.dot(q) * invDet;
    return t > epsilonMm && t < maxDistanceMm;
  };

  // Median splits keep the depth near log2(n / 4): 64 entries are far more than enough.
  std::array<int, 64> stack;
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[static_cast<std::size_t>(stack[--top])];
    if (!hitsBox(node)) continue;
    if (node.left < 0) {
      for (int i = node.first; i < node.first + node.count; ++i)
        if (hitsTriangle(triangles_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])]))
          return true;
      continue;
    }
    stack[top++] = node.left;
    stack[top++] = node.right;
  }
  return false;
}

}  // namespace skin
