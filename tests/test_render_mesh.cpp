// Renderer meshes: the OBJ round trip and its errors, the texture-space bake (coverage, texel
// size under UV stretch), the z-buffered camera view and the occlusion BVH.
#include <Eigen/Geometry>
#include <QTemporaryDir>
#include <QtTest>
#include <cmath>
#include <fstream>
#include <string>

#include "core/render/mesh.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::near;
using skin::test::nearAll;

namespace {

void writeAll(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// A size × size mm square at height z from (x0, y0), counter-clockwise seen from +z, with the
// UV square scaled by (su, sv).
Mesh square(double size, double z = 0, double x0 = 0, double y0 = 0, double su = 1, double sv = 1) {
  Mesh m;
  m.positions = {{x0, y0, z}, {x0 + size, y0, z}, {x0 + size, y0 + size, z}, {x0, y0 + size, z}};
  m.uvs = {{0, 0}, {su, 0}, {su, sv}, {0, sv}};
  m.normals = {{0, 0, 1}};
  auto c = [](int i) { return Mesh::Corner{i, i, 0}; };
  m.triangles = {{c(0), c(1), c(2)}, {c(0), c(2), c(3)}};
  return m;
}

// b's triangles after a's, indices shifted.
Mesh merged(Mesh a, const Mesh& b) {
  const int p = static_cast<int>(a.positions.size()), t = static_cast<int>(a.uvs.size()),
            n = static_cast<int>(a.normals.size());
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  a.uvs.insert(a.uvs.end(), b.uvs.begin(), b.uvs.end());
  a.normals.insert(a.normals.end(), b.normals.begin(), b.normals.end());
  for (auto tri : b.triangles) {
    for (auto& c : tri) c = {c.position + p, c.uv + t, c.normal + n};
    a.triangles.push_back(tri);
  }
  return a;
}

Eigen::Vector3d d(const Eigen::Vector3f& v) {
  return v.cast<double>();
}

// test_support's nearAll prints 3-vectors only.
void nearUv(const Eigen::Vector2d& actual, const Eigen::Vector2d& expected, double tol,
            const char* what) {
  CHECKED(near(actual.x(), expected.x(), tol, what));
  near(actual.y(), expected.y(), tol, what);
}

std::size_t at(int width, int x, int y) {
  return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
         static_cast<std::size_t>(x);
}

}  // namespace

class RenderMeshTest : public QObject {
  Q_OBJECT
 private slots:
  void objRoundTrip() {
    const int w = 8, h = 6;
    std::vector<float> height(w * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        height[at(w, x, y)] = static_cast<float>(
            0.5 * std::exp(-((x - 3.5) * (x - 3.5) + (y - 2.5) * (y - 2.5)) / 4));
    const Mesh mesh = meshFromHeightMap(height, w, h, 0.25);
    QCOMPARE(mesh.positions.size(), std::size_t(w * h));
    QCOMPARE(mesh.triangles.size(), std::size_t(2 * (w - 1) * (h - 1)));
    // Counter-clockwise from +z: every face normal points up.
    for (const auto& t : mesh.triangles) {
      const Eigen::Vector3d& a = mesh.positions[std::size_t(t[0].position)];
      const Eigen::Vector3d& b = mesh.positions[std::size_t(t[1].position)];
      const Eigen::Vector3d& c = mesh.positions[std::size_t(t[2].position)];
      QVERIFY((b - a).cross(c - a).z() > 0);
    }
    nearUv(mesh.uvs[at(w, 0, 0)], Eigen::Vector2d(0.5 / w, 1 - 0.5 / h), 1e-15, "uv (0, 0)");

    QTemporaryDir dir;
    QVERIFY(dir.isValid());
    const std::string path = dir.filePath("bump.obj").toStdString();
    writeObj(path, mesh);
    const Mesh back = loadObj(path);
    QCOMPARE(back.positions.size(), mesh.positions.size());
    QCOMPARE(back.uvs.size(), mesh.uvs.size());
    QCOMPARE(back.normals.size(), mesh.normals.size());
    QCOMPARE(back.triangles.size(), mesh.triangles.size());
    for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
      CHECKED(nearAll(back.positions[i], mesh.positions[i], 1e-9, "position"));
      CHECKED(nearUv(back.uvs[i], mesh.uvs[i], 1e-12, "uv"));
      CHECKED(nearAll(back.normals[i], mesh.normals[i], 1e-12, "normal"));
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      for (std::size_t k = 0; k < 3; ++k) {
        QCOMPARE(back.triangles[t][k].position, mesh.triangles[t][k].position);
        QCOMPARE(back.triangles[t][k].uv, mesh.triangles[t][k].uv);
      }

    // Without vn, normals come from the faces: a flat square's point up.
    writeAll(path,
             "v 0 0 0\nv 2 0 0\nv 2 2 0\nv 0 2 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
             "f 1/1 2/2 3/3 4/4\n");
    const Mesh flat = loadObj(path, 10.0);            // cm
    QCOMPARE(flat.triangles.size(), std::size_t(2));  // the quad, fanned
    nearAll(flat.positions[2], Eigen::Vector3d(20, 20, 0), 0, "scaled by the unit");
    for (const auto& t : flat.triangles)
      for (const auto& c : t)
        CHECKED(nearAll(flat.normals[std::size_t(c.normal)], Eigen::Vector3d(0, 0, 1), 1e-15,
                        "computed normal"));
  }

  void objErrors() {
    QTemporaryDir dir;
    QVERIFY(dir.isValid());
    auto errorFor = [&](const char* name, const std::string& text) {
      const std::string path = dir.filePath(name).toStdString();
      writeAll(path, text);
      return errorOf([&] { loadObj(path); });
    };
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n";

    QString e = errorOf([&] { loadObj(dir.filePath("absent.obj").toStdString()); });
    QVERIFY2(e.contains("absent.obj") && e.contains("no such file"), qPrintable(e));

    e = errorFor("nouv.obj", tri + "f 1 2 3\n");
    QVERIFY2(e.contains("nouv.obj:7:") && e.contains("missing UVs"), qPrintable(e));
    e = errorFor("nouv2.obj", tri + "vn 0 0 1\nf 1/1/1 2//1 3/3/1\n");
    QVERIFY2(e.contains("nouv2.obj:8:") && e.contains("corner 2") && e.contains("missing UVs"),
             qPrintable(e));

    e = errorFor("range.obj", tri + "f 1/1 2/2 9/3\n");
    QVERIFY2(e.contains("range.obj:7:") && e.contains("out of range") && e.contains("9"),
             qPrintable(e));
    e = errorFor("range2.obj", tri + "f -1/1 -2/2 -3/-4\n");
    QVERIFY2(e.contains("range2.obj:7:") && e.contains("out of range"), qPrintable(e));

    e = errorFor("nonmanifold.obj",
                 "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nvt 0 0\n"
                 "f 1/1 2/1 3/1\nf 2/1 1/1 4/1\nf 1/1 2/1 5/1\n");
    QVERIFY2(e.contains("nonmanifold.obj:9:") && e.contains("non-manifold") &&
                 e.contains("vertices 1 and 2"),
             qPrintable(e));

    e = errorFor("bad.obj", "v 0 0 0\nv 1 x 3\n");
    QVERIFY2(e.contains("bad.obj:2:") && e.contains("'x'"), qPrintable(e));

    e = errorFor("empty.obj", tri);
    QVERIFY2(e.contains("empty.obj") && e.contains("no faces"), qPrintable(e));
    // Zero-area faces are dropped; with nothing else left the file is unusable.
    e = errorFor("flat.obj", tri + "v 2 0 0\nf 1/1 2/2 4/3\n");
    QVERIFY2(e.contains("flat.obj") && e.contains("no usable faces"), qPrintable(e));

    // Negative indices are relative, and other statements are ignored.
    const std::string ok = dir.filePath("ok.obj").toStdString();
    writeAll(ok, "# comment\no thing\n" + tri + "s off\nusemtl skin\nf -3/-3 -2/-2 -1/-1\n");
    QCOMPARE(loadObj(ok).triangles.size(), std::size_t(1));
  }

  void bakeFlatAndStretched() {
    const int n = 16;
    const TextureBake bake = bakeTextureSpace(square(10), n, n);
    QCOMPARE(bake.width, n);
    QCOMPARE(bake.height, n);
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        const std::size_t i = at(n, x, y);
        QVERIFY2(bake.covered[i], qPrintable(QString("texel %1, %2").arg(x).arg(y)));
        CHECKED(near(bake.texelMm[i], 10.0 / n, 1e-6, "texelMm"));
        CHECKED(nearAll(d(bake.normal[i]), Eigen::Vector3d(0, 0, 1), 1e-6, "normal"));
        // Texel centre (x + 0.5, y + 0.5) is u = (x + 0.5)/n, v = 1 − (y + 0.5)/n.
        const Eigen::Vector3d expected(10 * (x + 0.5) / n, 10 * (1 - (y + 0.5) / n), 0);
        CHECKED(nearAll(d(bake.position[i]), expected, 1e-5, "position"));
      }
    }

    // UVs squashed to the lower half of the texture: the same 100 mm² on half the texels.
    const TextureBake half = bakeTextureSpace(square(10, 0, 0, 0, 1, 0.5), n, n);
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        const std::size_t i = at(n, x, y);
        QCOMPARE(bool(half.covered[i]), y >= n / 2);
        if (half.covered[i])
          CHECKED(near(half.texelMm[i], std::sqrt(100.0 / (n * n / 2)), 1e-6, "stretched texelMm"));
      }
    }
  }

  void viewAndZBuffer() {
    const Mesh back = square(10);
    const ViewCamera cam = frameMesh(back, 0, 0, 64, 48);
    nearAll(cam.target, Eigen::Vector3d(5, 5, 0), 1e-12, "target");
    QVERIFY(cam.eye.z() > 10);
    const ViewRaster r = rasterizeView(back, cam);
    const std::size_t centre = at(64, 32, 24);
    QVERIFY(r.covered[centre]);
    near(r.uv[centre].x(), 0.5, 0.03, "uv.x");
    near(r.uv[centre].y(), 0.5, 0.03, "uv.y");
    nearAll(d(r.normal[centre]), Eigen::Vector3d(0, 0, 1), 1e-6, "normal");
    QVERIFY(!r.covered[at(64, 0, 0)]);  // the square fits inside the frame
    // Row 0 is the top: the upper image half sees the upper (v > 0.5) half of the square.
    QVERIFY(r.covered[at(64, 32, 14)] && r.uv[at(64, 32, 14)].y() > 0.5);

    // A smaller square 2 mm in front hides the centre whichever comes first in the list.
    const Mesh front = square(4, 2, 3, 3);
    for (const Mesh& both : {merged(front, back), merged(back, front)}) {
      const ViewRaster z = rasterizeView(both, cam);
      QVERIFY(z.covered[centre]);
      near(z.position[centre].z(), 2, 1e-5, "occluder depth");
      QVERIFY(z.covered[at(64, 18, 24)]);
      near(z.position[at(64, 18, 24)].z(), 0, 1e-5, "beside the occluder");
    }

    // From behind, the normal is flipped to face the camera.
    const ViewRaster behind = rasterizeView(back, frameMesh(back, 180, 0, 64, 48));
    QVERIFY(behind.covered[centre]);
    nearAll(d(behind.normal[centre]), Eigen::Vector3d(0, 0, -1), 1e-6, "flipped normal");

    // Orthographic: the same framing.
    const ViewRaster ortho = rasterizeView(back, frameMesh(back, 0, 0, 64, 48, 0));
    QVERIFY(ortho.covered[centre] && !ortho.covered[at(64, 0, 0)]);
    near(ortho.uv[centre].x(), 0.5, 0.03, "ortho uv.x");
    near(ortho.uv[centre].y(), 0.5, 0.03, "ortho uv.y");
  }

  void bvhOcclusion() {
    const MeshBvh bvh(square(10));
    const Eigen::Vector3d down(0, 0, -1);
    QVERIFY(bvh.occluded({5, 5, 10}, down, 100));
    QVERIFY(!bvh.occluded({15, 5, 10}, down, 100));
    QVERIFY(!bvh.occluded({5, 5, 10}, down, 5));    // the hit is 10 mm away
    QVERIFY(!bvh.occluded({5, 5, 0}, -down, 100));  // leaving the surface: no self-hit
    QVERIFY(bvh.occluded({5, 5, -3}, -down, 100));  // from below: both sides count

    // A grid deep enough for inner nodes: rays down hit inside and miss outside it.
    const int n = 40;
    const Mesh grid = meshFromHeightMap(std::vector<float>(n * n, 1.0f), n, n, 0.5);
    const MeshBvh deep(grid);
    for (int k = 0; k < 39; ++k) {
      const double x = 0.13 + 0.5 * k, y = -(0.31 + 0.5 * ((k * 7) % 39));
      QVERIFY2(deep.occluded({x, y, 5}, down, 10), qPrintable(QString::number(k)));
      QVERIFY(!deep.occluded({x, y, 5}, down, 3.9));
      QVERIFY(!deep.occluded({x + 20, y, 5}, down, 10));
    }
  }
};

QTEST_APPLESS_MAIN(RenderMeshTest)
#include "test_render_mesh.moc"
