// Mesh reading (through assimp) and writing. Every file here but the bundled meshes is written
// by the test itself, byte by byte, from a cube (or tetrahedron) defined below; the loaded
// geometry is compared with that definition and with the solid's volume (divergence theorem),
// the bundled meshes with their own bytes, never with the reader's own output.

#include "schemas/mesh_io.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <regex>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "schemas/error.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

// The unit cube [-0.5, 0.5]^3: corner i = (x, y, z) with x = i & 1, y = (i >> 1) & 1,
// z = (i >> 2) & 1, minus 0.5. Faces counter-clockwise seen from outside.
std::array<double, 3> cube_corner(int i) { return {(i & 1) - 0.5, ((i >> 1) & 1) - 0.5, ((i >> 2) & 1) - 0.5}; }
const std::vector<std::array<int, 4>> kCubeQuads = {
    {0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};

// A tetrahedron with corners o, x, y, z (side 1 along the axes): volume 1/6.
const std::vector<std::array<double, 3>> kTetraVertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const std::vector<std::array<int, 3>> kTetraFaces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

using Tri = std::array<std::array<double, 3>, 3>;

// A triangle rotated so that its smallest corner comes first (orientation kept), so that two
// meshes with the same triangles compare equal whatever their vertex numbering.
Tri canonical(Tri t) {
  const auto first = std::min_element(t.begin(), t.end()) - t.begin();
  std::rotate(t.begin(), t.begin() + first, t.end());
  return t;
}

std::vector<Tri> triangles_of(const TriangleMesh& mesh) {
  std::vector<Tri> out;
  for (int t = 0; t < mesh.num_triangles(); ++t) {
    Tri tri;
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.triangles(c, t);
      EXPECT_GE(v, 0);
      EXPECT_LT(v, mesh.num_vertices());
      for (int k = 0; k < 3; ++k) tri[c][k] = mesh.vertices(k, v);
    }
    out.push_back(canonical(tri));
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The cube's quads fanned as (a b c), (a c d) - the splitting every reader must produce.
std::vector<Tri> expected_cube_triangles(double scale = 1.0) {
  std::vector<Tri> out;
  for (const auto& q : kCubeQuads) {
    for (const auto& tri : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      Tri t;
      for (int c = 0; c < 3; ++c) {
        const auto p = cube_corner(tri[c]);
        for (int k = 0; k < 3; ++k) t[c][k] = static_cast<float>(p[k] * scale);
      }
      out.push_back(canonical(t));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

double signed_volume(const TriangleMesh& mesh) {
  double v = 0.0;
  for (int t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, t)).cast<double>();
    const Eigen::Vector3d b = mesh.vertices.col(mesh.triangles(1, t)).cast<double>();
    const Eigen::Vector3d c = mesh.vertices.col(mesh.triangles(2, t)).cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

template <typename T>
void put(std::string* out, T value, bool big_endian = false) {
  std::array<char, sizeof(T)> b;
  std::memcpy(b.data(), &value, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(b.begin(), b.end());
  out->append(b.data(), b.size());
}

// Runs `f`, which must throw InputError whose message matches `pattern`.
void expect_input_error(const std::function<void()>& f, const std::string& pattern) {
  try {
    f();
    ADD_FAILURE() << "no InputError thrown; expected one matching " << pattern;
  } catch (const InputError& e) {
    EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern)))
        << "message \"" << e.what() << "\" does not match \"" << pattern << "\"";
  }
}

class MeshIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("insitu_mesh_io_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& content) {
    const fs::path p = dir_ / name;
    std::ofstream out(p, std::ios::binary);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    return p;
  }

  fs::path dir_;
};

std::string cube_ply_ascii() {
  std::string s = "ply\r\nformat ascii 1.0\r\ncomment a cube\r\nelement vertex 8\r\n"
                  "property float x\r\nproperty float y\r\nproperty float z\r\n"
                  "element face 6\r\nproperty list uchar int vertex_indices\r\nend_header\r\n";
  for (int i = 0; i < 8; ++i) {
    const auto p = cube_corner(i);
    s += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\r\n";
  }
  for (const auto& q : kCubeQuads) {
    s += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " +
         std::to_string(q[3]) + "\r\n";
  }
  return s;
}

// Binary PLY of the cube; big-endian ones also carry properties and an element to be skipped.
std::string cube_ply_binary(bool big_endian) {
  std::string s = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\nobj_info test\nelement vertex 8\n";
  if (big_endian) {
    s += "property uchar red\nproperty double x\nproperty double y\nproperty double z\nproperty float confidence\n"
         "element edge 2\nproperty int vertex1\nproperty int vertex2\n"
         "element face 6\nproperty list uint int vertex_index\nproperty list uchar float texcoord\n"
         "property short flags\nend_header\n";
  } else {
    s += "property float x\nproperty float y\nproperty float z\n"
         "element face 6\nproperty list uchar uint vertex_indices\nend_header\n";
  }
  for (int i = 0; i < 8; ++i) {
    const auto p = cube_corner(i);
    if (big_endian) {
      put<std::uint8_t>(&s, 200);
      for (double c : p) put<double>(&s, c, true);
      put<float>(&s, 0.5f, true);
    } else {
      for (double c : p) put<float>(&s, static_cast<float>(c));
    }
  }
  if (big_endian) {
    for (int e = 0; e < 2; ++e) { put<std::int32_t>(&s, e, true); put<std::int32_t>(&s, e + 1, true); }
  }
  for (const auto& q : kCubeQuads) {
    if (big_endian) {
      put<std::uint32_t>(&s, 4, true);
      for (int v : q) put<std::int32_t>(&s, v, true);
      put<std::uint8_t>(&s, 2);
      put<float>(&s, 0.25f, true);
      put<float>(&s, 0.75f, true);
      put<std::int16_t>(&s, -7, true);
    } else {
      put<std::uint8_t>(&s, 4);
      for (int v : q) put<std::uint32_t>(&s, static_cast<std::uint32_t>(v));
    }
  }
  return s;
}

std::string cube_obj() {
  // Absolute v/vt/vn references for some faces, relative (negative) ones for the rest.
  std::string s = "# a cube\nmtllib cube.mtl\no cube\n";
  for (int i = 0; i < 8; ++i) {
    const auto p = cube_corner(i);
    // Plain, homogeneous (w = 2: coordinates doubled) and coloured vertices.
    const double w = i % 3 == 1 ? 2.0 : 1.0;
    s += "v " + std::to_string(w * p[0]) + " " + std::to_string(w * p[1]) + " " + std::to_string(w * p[2]);
    s += i % 3 == 1 ? " 2.0\n" : i % 3 == 2 ? " 0.5 0.25 1\n" : "\n";
  }
  s += "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\ns off\nusemtl grey\n";
  const std::array<std::string, 3> forms = {"%d/1/1", "%d//1", "%d/2"};
  for (std::size_t f = 0; f < kCubeQuads.size(); ++f) {
    s += "f";
    for (int v : kCubeQuads[f]) {
      const int index = f % 2 == 0 ? v + 1 : v - 8;  // 1-based, or relative to the 8 vertices
      char buf[32];
      std::snprintf(buf, sizeof buf, forms[f % 3].c_str(), index);
      s += std::string(" ") + buf;
    }
    s += "\n";  // no trailing comment: assimp 5.2 refuses one after a face ("Invalid face index")
  }
  return s;
}

std::vector<std::array<int, 3>> cube_fanned_indices() {
  std::vector<std::array<int, 3>> out;
  for (const auto& q : kCubeQuads) {
    out.push_back({q[0], q[1], q[2]});
    out.push_back({q[0], q[2], q[3]});
  }
  return out;
}

std::string cube_stl_ascii() {
  std::string s = "solid cube\n";
  for (const auto& t : cube_fanned_indices()) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (int v : t) {
      const auto p = cube_corner(v);
      s += "      vertex " + std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid cube\n";
}

std::string cube_stl_binary() {
  std::string s = "solid but actually binary";  // a binary header may begin with "solid"
  s.resize(80, ' ');
  const auto tris = cube_fanned_indices();
  put<std::uint32_t>(&s, static_cast<std::uint32_t>(tris.size()));
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) put<float>(&s, 0.0f);
    for (int v : t) {
      for (double c : cube_corner(v)) put<float>(&s, static_cast<float>(c));
    }
    put<std::uint16_t>(&s, 0);
  }
  return s;
}

std::string cube_off() {
  std::string s = "OFF\n# a cube\n8 6 12\n\n";
  for (int i = 0; i < 8; ++i) {
    const auto p = cube_corner(i);
    s += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "  # corner\n";
  }
  for (const auto& q : kCubeQuads) {
    s += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " +
         std::to_string(q[3]) + " 255 0 0\n";  // trailing colour
  }
  return s;
}

TEST_F(MeshIoTest, EveryFormatLoadsTheSameCube) {
  const std::vector<std::pair<std::string, std::string>> files = {
      {"cube_ascii.ply", cube_ply_ascii()},        {"cube_le.ply", cube_ply_binary(false)},
      {"cube_be.PLY", cube_ply_binary(true)},      {"cube.obj", cube_obj()},
      {"cube_ascii.stl", cube_stl_ascii()},        {"cube_binary.stl", cube_stl_binary()},
      {"cube.off", cube_off()}};
  const std::vector<Tri> expected = expected_cube_triangles();
  for (const auto& [name, content] : files) {
    SCOPED_TRACE(name);
    const TriangleMesh mesh = load_mesh(write(name, content));
    EXPECT_EQ(mesh.num_triangles(), 12);
    EXPECT_EQ(mesh.num_vertices(), 8);  // STL and OBJ corners are welded
    EXPECT_EQ(triangles_of(mesh), expected);
    EXPECT_NEAR(signed_volume(mesh), 1.0, 1e-6);
  }
}

TEST_F(MeshIoTest, FromMemoryWithAFormatHint) {
  // A binary STL has no signature: the hint picks the reader.
  const std::string stl = cube_stl_binary();
  EXPECT_EQ(triangles_of(load_mesh_from_memory(stl, "stl", "cube bytes")), expected_cube_triangles());
  EXPECT_EQ(triangles_of(load_mesh_from_memory(cube_off(), "off", "cube bytes", 2.0)), expected_cube_triangles(2.0));
  expect_input_error([&] { load_mesh_from_memory(stl.substr(0, 100), "stl", "cut bytes"); }, "^cut bytes: assimp: ");
  expect_input_error([&] { load_mesh_from_memory("", "ply", "no bytes"); }, "^no bytes: assimp: ");
}

TEST_F(MeshIoTest, ScaleMultipliesVertices) {
  const TriangleMesh mesh = load_mesh(write("cube.off", cube_off()), 0.25);
  EXPECT_EQ(triangles_of(mesh), expected_cube_triangles(0.25));
  EXPECT_NEAR(signed_volume(mesh), 0.25 * 0.25 * 0.25, 1e-9);
}

TEST_F(MeshIoTest, TetrahedronInPlyWithVertexIndexName) {
  std::string s = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
                  "property double z\nproperty uchar alpha\nelement face 4\n"
                  "property list int int vertex_index\nend_header\n";
  for (const auto& v : kTetraVertices) s += std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + " 9\n";
  for (const auto& f : kTetraFaces) s += "3 " + std::to_string(f[0]) + " " + std::to_string(f[1]) + " " + std::to_string(f[2]) + "\n";
  const TriangleMesh mesh = load_mesh(write("tetra.ply", s));
  ASSERT_EQ(mesh.num_triangles(), 4);
  for (int t = 0; t < 4; ++t) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(mesh.triangles(c, t), kTetraFaces[t][c]);
  }
  EXPECT_NEAR(signed_volume(mesh), 1.0 / 6.0, 1e-12);
}

// Standard base64 (RFC 4648) of `bytes`, for a glTF data URI.
std::string base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    std::uint32_t n = static_cast<std::uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) n |= static_cast<std::uint8_t>(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) n |= static_cast<std::uint8_t>(bytes[i + 2]);
    out += kAlphabet[(n >> 18) & 63];
    out += kAlphabet[(n >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(n >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[n & 63] : '=';
  }
  return out;
}

TEST_F(MeshIoTest, GltfNodesArePosedByTheirTransforms) {
  // glTF 2.0, not a contract format: one tetrahedron mesh used by two nodes. Node 0 scales by 2
  // and moves by (1, 2, 3); node 1, its child, moves by (0, 0, 10) within node 0. So the file
  // holds the tetrahedron at p -> 2 p + (1, 2, 3) and at p -> 2 p + (1, 2, 23).
  std::string buffer;
  for (const auto& f : kTetraFaces) {
    for (int v : f) put<std::uint16_t>(&buffer, static_cast<std::uint16_t>(v));
  }
  for (const auto& v : kTetraVertices) {
    for (double c : v) put<float>(&buffer, static_cast<float>(c));
  }
  ASSERT_EQ(buffer.size(), 72u);
  const std::string gltf = R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
    "nodes": [{"translation": [1, 2, 3], "scale": [2, 2, 2], "mesh": 0, "children": [1]},
              {"translation": [0, 0, 10], "mesh": 0}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 1}, "indices": 0}]}],
    "buffers": [{"byteLength": 72, "uri": "data:application/octet-stream;base64,)" + base64(buffer) + R"("}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 24},
                    {"buffer": 0, "byteOffset": 24, "byteLength": 48}],
    "accessors": [{"bufferView": 0, "componentType": 5123, "count": 12, "type": "SCALAR"},
                  {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3",
                   "min": [0, 0, 0], "max": [1, 1, 1]}]})";
  const double scale = 0.5;
  std::vector<Tri> expected;
  for (double dz : {3.0, 23.0}) {
    for (const auto& f : kTetraFaces) {
      Tri t;
      for (int c = 0; c < 3; ++c) {
        const auto& v = kTetraVertices[f[c]];
        const double p[3] = {2 * v[0] + 1, 2 * v[1] + 2, 2 * v[2] + dz};
        for (int k = 0; k < 3; ++k) t[c][k] = static_cast<float>(p[k] * scale);
      }
      expected.push_back(canonical(t));
    }
  }
  std::sort(expected.begin(), expected.end());
  const TriangleMesh mesh = load_mesh(write("tetra.gltf", gltf), scale);
  EXPECT_EQ(mesh.num_vertices(), 8);
  EXPECT_EQ(triangles_of(mesh), expected);
  EXPECT_NEAR(signed_volume(mesh), 2 * 8 * scale * scale * scale / 6.0, 1e-9);
}

// The bundled meshes read exactly as their bytes say (float x y z; uchar count, int indices):
// the vertices in file order, the faces as listed. Scene outputs depend on it.
TEST_F(MeshIoTest, BundledMeshesKeepTheirVerticesAndFaces) {
  for (const char* name : {"mug.ply", "watering_can.ply"}) {
    SCOPED_TRACE(name);
    const fs::path file = fs::path(INSITU_DATASETS_DIR) / "meshes" / name;
    std::ifstream in(file, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t body = bytes.find("end_header\n") + 11;
    ASSERT_NE(bytes.find("format binary_little_endian 1.0\n"), std::string::npos);
    const auto count_of = [&](const std::string& element) {
      const std::size_t at = bytes.find("element " + element + " ");
      return std::stoi(bytes.substr(at + 9 + element.size()));
    };
    const int nv = count_of("vertex"), nf = count_of("face");
    Eigen::Matrix3Xf vertices(3, nv);
    std::memcpy(vertices.data(), bytes.data() + body, 12 * static_cast<std::size_t>(nv));
    Eigen::Matrix3Xi faces(3, nf);
    std::size_t at = body + 12 * static_cast<std::size_t>(nv);
    for (int f = 0; f < nf; ++f, at += 13) {
      ASSERT_EQ(bytes[at], 3);
      std::memcpy(faces.col(f).data(), bytes.data() + at + 1, 12);
    }
    ASSERT_EQ(at, bytes.size());
    const TriangleMesh mesh = load_mesh(file);
    EXPECT_EQ(mesh.vertices, vertices);
    EXPECT_EQ(mesh.triangles, faces);
  }
}

TEST_F(MeshIoTest, WritePlyMeshRoundTrip) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, 4);
  mesh.triangles.resize(3, 4);
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < 3; ++k) mesh.vertices(k, i) = static_cast<float>(kTetraVertices[i][k] * 1.3 + 0.1 * k);
    for (int c = 0; c < 3; ++c) mesh.triangles(c, i) = kTetraFaces[i][c];
  }
  const fs::path p = dir_ / "out.ply";
  write_ply_mesh(p, mesh);
  const TriangleMesh back = load_mesh(p);
  EXPECT_EQ(back.vertices, mesh.vertices);
  EXPECT_EQ(back.triangles, mesh.triangles);
  // Nothing but the file itself is left in the folder (the temporary was renamed).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

// assimp 5.2 skips a binary PLY's first data byte when it is a line end (its issue 5341); a mesh
// whose first vertex begins with 0x0a, '\r', '\0' or '\f' must still read back exactly.
TEST_F(MeshIoTest, BinaryPlyWhoseDataBeginsWithALineEndByte) {
  for (const std::uint32_t low : {0x0au, 0x0du, 0x00u, 0x0cu}) {
    TriangleMesh mesh;
    mesh.vertices.resize(3, 4);
    mesh.triangles.resize(3, 4);
    for (int i = 0; i < 4; ++i) {
      for (int k = 0; k < 3; ++k) mesh.vertices(k, i) = static_cast<float>(kTetraVertices[i][k]);
      for (int c = 0; c < 3; ++c) mesh.triangles(c, i) = kTetraFaces[i][c];
    }
    mesh.vertices(0, 0) = std::bit_cast<float>(0x3f000000u | low);  // 0.5 and a bit
    const fs::path p = dir_ / "first_byte.ply";
    write_ply_mesh(p, mesh);
    std::ifstream in(p, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_EQ(static_cast<unsigned char>(bytes[bytes.find("end_header\n") + 11]), low);
    const TriangleMesh back = load_mesh(p);
    EXPECT_EQ(back.vertices, mesh.vertices) << low;
    EXPECT_EQ(back.triangles, mesh.triangles) << low;
    const TriangleMesh from_memory = load_mesh_from_memory(bytes, "ply", "first_byte.ply");
    EXPECT_EQ(from_memory.triangles, mesh.triangles) << low;
  }
}

TEST_F(MeshIoTest, WritePlyPointsRoundTrip) {
  PointSet points(5, /*with_normals=*/true, /*with_counts=*/true);
  for (int i = 0; i < 5; ++i) {
    points.mutable_xyz().col(i) = Eigen::Vector3f(0.1f * i, -0.2f * i, 3.0f + i);
    points.mutable_normals().col(i) = Eigen::Vector3f(1, i, 0).normalized();
    points.mutable_scan_count()[i] = static_cast<std::uint16_t>(100 * i);
  }
  const fs::path p = dir_ / "points.ply";
  write_ply_points(p, points);
  const PointSet back = load_ply_points(p);
  ASSERT_EQ(back.size(), 5u);
  ASSERT_TRUE(back.has_normals());
  ASSERT_TRUE(back.has_counts());
  EXPECT_EQ(back.xyz(), points.xyz());
  EXPECT_EQ(back.normals(), points.normals());
  EXPECT_EQ(back.scan_count(), points.scan_count());
  // The layout on disk: each vertex record is 6 floats and a little-endian ushort.
  std::ifstream in(p, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t body = bytes.find("end_header\n") + 11;
  ASSERT_NE(bytes.find("property float nz\nproperty ushort scan_count\nend_header\n"), std::string::npos);
  ASSERT_EQ(bytes.size(), body + 5 * 26);
  for (int i = 0; i < 5; ++i) {
    const auto lo = static_cast<std::uint8_t>(bytes[body + 26 * i + 24]);
    const auto hi = static_cast<std::uint8_t>(bytes[body + 26 * i + 25]);
    EXPECT_EQ(lo | hi << 8, 100 * i);
  }

  PointSet bare(3);
  bare.mutable_xyz().setConstant(2.5f);
  write_ply_points(p, bare);  // replaces the previous file
  const PointSet bare_back = load_ply_points(p);
  EXPECT_FALSE(bare_back.has_normals());
  EXPECT_FALSE(bare_back.has_counts());
  EXPECT_EQ(bare_back.xyz(), bare.xyz());

  // An empty model (a run that saw nothing) reads back empty, with or without normals.
  for (const bool normals : {false, true}) {
    write_ply_points(p, PointSet(0, normals, true));
    const PointSet none = load_ply_points(p);
    EXPECT_EQ(none.size(), 0u);
    EXPECT_EQ(none.has_normals(), normals);
  }
}

TEST_F(MeshIoTest, MissingFileNamesTheFile) {
  const fs::path p = dir_ / "nowhere.ply";
  expect_input_error([&] { load_mesh(p); }, "nowhere\\.ply: .*not found");
  expect_input_error([&] { load_ply_points(p); }, "nowhere\\.ply: .*not found");
  expect_input_error([&] { load_mesh(dir_); }, "is a folder");
}

// assimp's own words follow "FILE: assimp: "; they are not checked beyond that. Each cut
// must be refused, not read as a smaller mesh.
TEST_F(MeshIoTest, TruncatedFiles) {
  const std::string full = cube_ply_binary(false);
  const std::size_t header_size = full.find("end_header\n") + 11;
  // Not tested: an ascii PLY cut inside its face list, which assimp 5.2 reads without notice
  // (the missing numbers repeat earlier ones), so no check of ours can see it.
  const std::string ascii = cube_ply_ascii();
  const std::size_t ascii_header = ascii.find("end_header\r\n") + 12;
  for (const auto& [name, content] :
       std::vector<std::pair<std::string, std::string>>{{"cut_faces.ply", full.substr(0, full.size() - 5)},
                                                        {"cut_vertices.ply", full.substr(0, header_size + 12 * 3 + 4)},
                                                        {"cut.stl", cube_stl_binary().substr(0, 84 + 50 * 5 + 7)},
                                                        {"short.off", "OFF\n8 6 0\n0 0 0\n"},
                                                        // assimp 5.2 aborts on it when asked to triangulate
                                                        {"cut_ascii_vertices.ply", ascii.substr(0, ascii_header + 40)}}) {
    SCOPED_TRACE(name);
    expect_input_error([&] { load_mesh(write(name, content)); },
                       "^" + (dir_ / name).string() +
                           ": (assimp: .|a face without vertices: truncated|element (vertex|face) "
                           "record [0-9]+: binary PLY (data ends before it|list of))");
  }
}

TEST_F(MeshIoTest, PointCloudsOfOtherLayoutsReadThroughAssimp) {
  // An ascii PLY with doubles and an extra property, as another tool might write.
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
                          "property double z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                          "property uchar red\nend_header\n0.5 -1 2 0 0 1 7\n3 4.25 -0.125 1 0 0 9\n";
  const PointSet points = load_ply_points(write("foreign.ply", ply));
  ASSERT_EQ(points.size(), 2u);
  ASSERT_TRUE(points.has_normals());
  EXPECT_FALSE(points.has_counts());
  Eigen::Matrix3Xf xyz(3, 2), normals(3, 2);
  xyz << 0.5f, 3.0f, -1.0f, 4.25f, 2.0f, -0.125f;
  normals << 0, 1, 0, 0, 1, 0;
  EXPECT_EQ(points.xyz(), xyz);
  EXPECT_EQ(points.normals(), normals);
  EXPECT_EQ(load_ply_points_from_memory(ply, "foreign bytes").xyz(), xyz);
  // An OBJ's vertices are a cloud too.
  EXPECT_EQ(load_ply_points(write("cube.obj", cube_obj())).size(), 24u);  // a vertex per corner
}

TEST_F(MeshIoTest, TruncatedOwnPointCloud) {
  PointSet points(4, /*with_normals=*/true);
  points.mutable_xyz().setConstant(1.5f);
  points.mutable_normals().setConstant(0.5f);
  const fs::path p = dir_ / "model.ply";
  write_ply_points(p, points);
  std::ifstream in(p, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const std::size_t cut : {std::size_t{1}, std::size_t{24}, std::size_t{30}}) {
    SCOPED_TRACE(cut);
    expect_input_error([&] { load_ply_points(write("cut_points.ply", bytes.substr(0, bytes.size() - cut))); },
                       "cut_points\\.ply: element vertex: the header declares 4 vertices of 24 bytes, but .* truncated");
  }
  expect_input_error([&] { load_ply_points(write("long_points.ply", bytes + "x")); }, "long_points\\.ply: element vertex: ");
  std::string nan = bytes;
  const float bad = std::nanf("");
  std::memcpy(nan.data() + bytes.find("end_header\n") + 11 + 24 + 4, &bad, 4);  // vertex 1's y
  expect_input_error([&] { load_ply_points(write("nan_points.ply", nan)); }, "nan_points\\.ply: vertex 1: non-finite");
}

// assimp 5.2 loops forever on a PLY header without end_header; load_mesh refuses it first.
TEST_F(MeshIoTest, PlyHeaderWithoutEndHeader) {
  const std::string full = cube_ply_binary(false);
  for (const std::string& cut : {full.substr(0, 40), std::string("ply\nformat ascii 1.0\nelement vertex 3\n"),
                                 std::string("PLY\nformat ascii 1.0\ncomment end_header\n"),
                                 std::string("ply\nformat ascii 1.0\nend_headerg 0 0\n"),
                                 std::string("ply\nformat ascii 1.0\ncomment\r\rend_header\n"),
                                 std::string("ply\nformat ascii 1.0\ncomment \0\nend_header\n", 42),
                                 std::string("ply\nformat ascii 1.0\ncomment \f\nend_header\n"),
                                 std::string("ply\nformat ascii 1.0\ncomment\r x\nend_header\n")}) {
    SCOPED_TRACE(cut);
    expect_input_error([&] { load_mesh(write("cut_header.ply", cut)); }, "cut_header\\.ply: header: .*end_header");
    expect_input_error([&] { load_mesh(write("cut_header.obj", cut)); }, "cut_header\\.obj: header: .*end_header");
    expect_input_error([&] { load_ply_points(write("cut_header.ply", cut)); }, "cut_header\\.ply: header: ");
    expect_input_error([&] { load_mesh_from_memory(cut, "ply", "cut bytes"); }, "cut bytes: header: ");
  }
}

// assimp 5.2 sizes its arrays by the first vertex and the first face element and writes later
// ones past them (heap corruption; mesh_fuzz found it): a second non-empty element of a kind is
// refused, "comment vertex N" included, which assimp parses as an element.
TEST_F(MeshIoTest, PlyHeaderWithASecondVertexOrFaceElement) {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::string faces = "element face 1\nproperty list uchar int vertex_indices\n";
  const std::string data = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz;
  for (const std::string& ply :
       {head + "element vertex 3\n" + xyz + faces + "end_header\n0 0 0\n" + data,
        head + "comment vertex 3\n" + xyz + faces + "end_header\n0 0 0\n" + data,
        "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + "  element  tristrips 1\n" +
            "property list int int vertex_indices\n" + faces + "end_header\n0 1 2\n" + data,
        "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + faces + faces + "end_header\n" + data +
            "3 0 1 2\n"}) {
    SCOPED_TRACE(ply);
    const std::string pattern =
        "header: PLY header declares a second (vertex|face or tristrips) element";
    expect_input_error([&] { load_mesh(write("twice.ply", ply)); }, "twice\\.ply: " + pattern);
    expect_input_error([&] { load_ply_points(write("twice.ply", ply)); },
                       "twice\\.ply: " + pattern);
    expect_input_error([&] { load_mesh_from_memory(ply, "ply", "twice bytes"); },
                       "twice bytes: " + pattern);
  }
  // Elements of no records write nothing, and other words after "comment" are comments: read.
  for (const std::string& ply :
       {"ply\nformat ascii 1.0\ncomment vertex colours dropped\nelement vertex 0\n" + xyz +
            "element vertex 3\n" + xyz + faces + "comment face 00\nend_header\n" + data,
        "ply\nformat ascii 1.0\ncomment vertexes: 3\nelement vertex 3\n" + xyz + faces +
            "comment faces 2\nend_header\n" + data}) {
    SCOPED_TRACE(ply);
    const TriangleMesh mesh = load_mesh_from_memory(ply, "ply", "once bytes");
    EXPECT_EQ(mesh.num_vertices(), 3);
    EXPECT_EQ(mesh.num_triangles(), 1);
  }
}

// assimp 5.2 sizes its arrays by the file's counts before reading the data (mesh_fuzz: a list
// of 0x8000000c items in a 568-byte file made it allocate gigabytes): the data is walked by the
// header first, and counts or list lengths that need more bytes than are left are refused.
TEST_F(MeshIoTest, PlyCountsBeyondTheData) {
  const auto strip = [](const std::string& count_type, std::uint32_t length) {
    std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                    "property float y\nproperty float z\nelement tristrips 1\nproperty list " +
                    count_type + " int vertex_indices\nend_header\n";
    for (int i = 0; i < 9; ++i) put<float>(&s, i == 4 || i == 6 ? 1.0f : 0.0f);
    put<std::uint32_t>(&s, length);
    for (std::int32_t i = 0; i < 3; ++i) put<std::int32_t>(&s, i);
    return s;
  };
  const std::string full = cube_ply_binary(false);
  const std::string header = full.substr(0, full.find("end_header\n") + 11);
  const auto with = [](std::string s, const std::string& from, const std::string& to) {
    return s.replace(s.find(from), from.size(), to);
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {strip("uint", 0x7ffffff0u), "element tristrips record 0: binary PLY list of 2147483632"},
      {strip("int", 0x8000000cu), "element tristrips record 0: binary PLY list of negative length"},
      {full.substr(0, full.size() - 20), "element face record 4: binary PLY list of 4 items, more"},
      {full.substr(0, header.size() + 50), "element vertex record 4: binary PLY data ends before"},
      {with(full, "face 6", "face 4000000000"), "element face record 6: binary PLY data ends"},
      {with(full, "vertex 8", "vertex 100000000"), "element vertex record [0-9]+: binary PLY data"},
      {with(full, "vertex 8", "vertex 99999999999"), "header: PLY element count out of range"},
      {with(full, "obj_info test", "comment 9 records"), "header: PLY header with a comment"},
      {with(full, "property float y", "property float16 y"), "header: .* of an unknown type"},
      {with(cube_ply_ascii(), "vertex 8", "vertex 2000000"), "data: PLY header declares 2000006"},
      {with(cube_ply_ascii(), "\r\n4 ", "\r\n3000000000 "), "element face record 0: PLY list"},
      // A NUL ends a line for assimp: the face record after it is a length wrapping to gigabytes.
      {with(cube_ply_ascii(), "\r\n4 ", std::string("\r\n\0", 3) + "1111111111111 "),
       "element face record 1: PLY list longer"},
  };
  for (const auto& [ply, pattern] : cases) {
    SCOPED_TRACE(pattern);
    expect_input_error([&] { load_mesh(write("counts.ply", ply)); }, "counts\\.ply: " + pattern);
    expect_input_error([&] { load_ply_points(write("counts.ply", ply)); },
                       "counts\\.ply: " + pattern);
    expect_input_error([&] { load_mesh_from_memory(ply, "ply", "counts bytes"); },
                       "counts bytes: " + pattern);
  }
  // assimp's line reader skips from a leading line end to the next '\n' and finds its magic
  // there (mesh_fuzz: a hang): refused before any other check.
  for (const std::string& lead :
       {std::string(1, '\0') + "x\n", std::string("\n"), std::string("\r\n")}) {
    const std::string ply = lead + full;
    const std::string pattern = "header: PLY magic after a leading line-end byte";
    expect_input_error([&] { load_mesh(write("lead.ply", ply)); }, "lead\\.ply: " + pattern);
    expect_input_error([&] { load_ply_points(write("lead.ply", ply)); }, "lead\\.ply: " + pattern);
    expect_input_error([&] { load_mesh_from_memory(ply, "ply", "lead"); }, "lead: " + pattern);
  }
  // The same files with counts that fit read, and so do the bundled meshes.
  EXPECT_EQ(load_mesh_from_memory(strip("uint", 3), "ply", "strip").num_triangles(), 1);
  EXPECT_EQ(load_mesh_from_memory(full, "ply", "cube").num_triangles(), 12);
  for (const char* mesh : {"mug.ply", "watering_can.ply"}) {
    SCOPED_TRACE(mesh);
    const fs::path file = fs::path(INSITU_SOURCE_DIR) / "datasets" / "meshes" / mesh;
    EXPECT_GT(load_mesh(file).num_triangles(), 0);
  }
}

TEST_F(MeshIoTest, BadIndex) {
  std::string ply = cube_ply_ascii();
  ply.replace(ply.rfind("4 1 3 7 5"), 9, "4 1 3 8 5");  // the last face names vertex 8 of 8
  expect_input_error([&] { load_mesh(write("bad.ply", ply)); }, "bad\\.ply: assimp: ");
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n";
  expect_input_error([&] { load_mesh(write("bad.obj", obj)); }, "bad\\.obj: assimp: ");
  // assimp 5.2's OFF reader does not refuse an index out of range: it logs an error and uses
  // the last vertex instead. The result is a valid mesh, of the file's vertices.
  const std::string off = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n";
  const TriangleMesh repaired = load_mesh(write("bad.off", off));
  ASSERT_EQ(repaired.num_triangles(), 1);
  EXPECT_EQ(repaired.num_vertices(), 3);
  EXPECT_EQ(repaired.triangles.col(0), Eigen::Vector3i(0, 1, 2));
}

TEST_F(MeshIoTest, OtherMalformedFiles) {
  expect_input_error([&] { load_mesh(write("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")); },
                     "nan\\.obj: vertex 0: coordinate not finite");
  expect_input_error([&] { load_mesh(write("huge.off", "OFF\n3 1 0\n3e38 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), 10.0); },
                     "huge\\.off: vertex 0: coordinate not finite after the node transforms and scaling by 10");
  expect_input_error([&] { load_mesh(write("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n")); },
                     "lines\\.obj: mesh has no triangles");
  expect_input_error([&] { load_mesh(write("points.obj", "v 0 0 0\n")); }, "points\\.obj: ");
  expect_input_error([&] { load_mesh(write("cube.xyz", "1 2 3\n")); }, "cube\\.xyz: unknown mesh format '\\.xyz'");
  // assimp reads 3DS and Quick3D, but insitu lets it use only its mesh formats' readers.
  expect_input_error([&] { load_mesh(write("cube.3ds", "MM")); }, "cube\\.3ds: unknown mesh format '\\.3ds'");
  std::string q3d = "quick3Do";  // a Quick3D header, given as glTF
  q3d.resize(72, '\0');
  expect_input_error([&] { load_mesh_from_memory(q3d, "gltf", "q3d bytes"); },
                     "^q3d bytes: assimp: ");
  expect_input_error([&] { load_mesh(write("word.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                      "property float y\nproperty float z\nelement face 1\n"
                                                      "property list uchar int vertex_indices\nend_header\n"
                                                      "0 zero 0\n")); },
                     "word\\.ply: assimp: ");
  expect_input_error([&] { load_mesh(write("text.stl", "this is not a mesh\n")); }, "text\\.stl: assimp: ");
}

}  // namespace
}  // namespace insitu
