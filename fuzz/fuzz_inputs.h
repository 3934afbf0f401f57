#pragma once
/// @file
/// One function per hostile-input parser: the body of each libFuzzer target in fuzz/ and of the
/// corpus replay test (tests/fuzz/corpus_test.cpp), so a finding replays through exactly the
/// code the fuzzer ran. Each feeds `bytes` to the normal parser and returns true if the input was
/// accepted, false if it was rejected with an InputError (the CLI's exit 2). Any other
/// exception escapes (a finding), and a broken invariant of an accepted input aborts (a finding).
///
/// Header-only on purpose: the fuzz build (INSITU_FUZZ, clang) compiles it into each target
/// beside insitu_schemas and pipeline/executor_protocol.cpp only.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <unistd.h>

#include "pipeline/executor_protocol.h"
#include "schemas/dataset.h"
#include "schemas/error.h"
#include "schemas/mesh_io.h"
#include "schemas/png_io.h"
#include "schemas/scene.h"

namespace insitu::fuzz {

/// Aborts (a libFuzzer finding; a failed test) when an accepted input broke an invariant.
inline void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "insitu fuzz: accepted input breaks: %s\n", what);
    std::abort();
  }
}

inline std::string as_text(std::span<const std::uint8_t> bytes) {
  return std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

/// A scene file's text through parse_scene() (what load_scene() does after reading the file),
/// as if the file were `scene_file`: mesh paths resolve against its folder, so a path such as
/// "../meshes/mug.ply" exists when `scene_file` is in datasets/scenes/.
inline bool scene_input(std::span<const std::uint8_t> bytes, const std::filesystem::path& scene_file) {
  Scene scene;
  try {
    scene = parse_scene(as_text(bytes), scene_file);
  } catch (const InputError&) {
    return false;
  }
  check(scene.workspace.resolution_m > 0 && std::isfinite(scene.workspace.resolution_m), "resolution_m > 0");
  check((scene.workspace.box.min.array() < scene.workspace.box.max.array()).all(), "workspace min < max");
  check(scene.scanner.width > 0 && scene.scanner.height > 0, "scanner size > 0");
  check(scene.scanner.min_range_m < scene.scanner.max_range_m, "min_range_m < max_range_m");
  return true;
}

/// A scratch dataset folder: DIR/scans/0000.png .. 0003.png, 256 x 256 16-bit images (the
/// bundled scenes' scanner size), so that a fuzzed dataset.json can name files that exist.
/// Removed at exit.
class ScratchDataset {
 public:
  static constexpr int kScans = 4;
  ScratchDataset()
      : dir_(std::filesystem::temp_directory_path() /
             ("insitu_fuzz_dataset_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(dir_ / "scans");
    Gray16Image image(256, 256);
    for (int i = 0; i < kScans; ++i) {
      image.value[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(1000 + i);
      char name[32];
      std::snprintf(name, sizeof name, "scans/%04d.png", i);
      write_png_gray16(dir_ / name, image);
    }
  }
  ~ScratchDataset() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  ScratchDataset(const ScratchDataset&) = delete;
  ScratchDataset& operator=(const ScratchDataset&) = delete;
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

/// `bytes` as DIR/dataset.json through read_dataset(), then up to the first four listed scans
/// through read_scan() (PNG size check and decoding).
inline bool dataset_input(std::span<const std::uint8_t> bytes) {
  static ScratchDataset scratch;
  {  // a plain write: the atomic one fsyncs, too slow for thousands of inputs a second
    std::ofstream out(scratch.dir() / "dataset.json", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    check(static_cast<bool>(out.flush()), "the scratch dataset.json is written");
  }
  try {
    const Dataset dataset = read_dataset(scratch.dir());
    check(dataset.range_scale_m > 0 && std::isfinite(dataset.range_scale_m), "range_scale_m > 0");
    for (std::size_t i = 0; i < dataset.scans.size() && i < ScratchDataset::kScans; ++i) {
      const Scan scan = read_scan(dataset, i);
      check(scan.image.width == dataset.scanner.width && scan.image.height == dataset.scanner.height,
            "scan image has the scanner's size");
    }
  } catch (const InputError&) {
    return false;
  }
  return true;
}

/// `bytes` as a PNG file's contents through decode_png_gray16() with no expected size (the
/// widest acceptance); an accepted image must survive encode_png_gray16() and decoding again.
inline bool png_input(std::span<const std::uint8_t> bytes) {
  Gray16Image image;
  try {
    image = decode_png_gray16(bytes, "fuzz.png");
  } catch (const InputError&) {
    return false;
  }
  check(image.width > 0 && image.height > 0, "image size > 0");
  check(image.value.size() == static_cast<std::size_t>(image.width) * image.height, "value size = w * h");
  const std::vector<std::uint8_t> encoded = encode_png_gray16(image);
  const Gray16Image again = decode_png_gray16(encoded, "re-encoded.png", image.width, image.height);
  check(again.value == image.value, "decode(encode(image)) == image");
  return true;
}

/// "FORMAT\nBYTES": BYTES as a mesh file of extension FORMAT (ply, obj, stl, off, gltf, glb or
/// dae) through load_mesh_from_memory(), as a scene's mesh is read; with FORMAT
/// "points", as a point cloud through load_ply_points_from_memory(), as evaluate reads a model.
/// Inputs without a known FORMAT are ignored (false). An accepted mesh has a triangle, finite
/// vertices and every index in range; an accepted cloud has finite points.
inline bool mesh_input(std::span<const std::uint8_t> bytes) {
  const std::string text = as_text(bytes);
  const std::size_t newline = text.find('\n');
  if (newline == std::string::npos || newline == 0 || newline > 16) return false;
  const std::string format = text.substr(0, newline);
  const std::string_view body = std::string_view(text).substr(newline + 1);
  try {
    if (format == "points") {
      const PointSet points = load_ply_points_from_memory(body, "fuzz.ply");
      check(points.xyz().allFinite(), "finite points");
      return true;
    }
    if (!is_mesh_format_supported("fuzz." + format)) return false;
    const TriangleMesh mesh = load_mesh_from_memory(body, format, "fuzz." + format);
    check(mesh.num_triangles() > 0, "a mesh has a triangle");
    check(mesh.vertices.allFinite(), "finite vertices");
    check((mesh.triangles.array() >= 0).all() && (mesh.triangles.array() < mesh.num_vertices()).all(),
          "indices in range");
  } catch (const InputError&) {
    return false;
  }
  return true;
}

/// "OP\nLINE": LINE (one response line without its '\n') as the driver's answer to request OP
/// (hello, move, scan, relocate or bye), through parse_protocol_response() and the op's reader,
/// as ExternalExecutor does. Inputs without a known OP are ignored (false).
inline bool executor_response_input(std::span<const std::uint8_t> bytes) {
  const std::string text = as_text(bytes);
  const std::size_t newline = text.find('\n');
  if (newline == std::string::npos) return false;
  const std::string op = text.substr(0, newline);
  if (op != "hello" && op != "move" && op != "scan" && op != "relocate" && op != "bye")
    return false;
  const std::string line = text.substr(newline + 1);
  try {
    const ProtocolResponse response = parse_protocol_response(line, op);
    if (response.failure) {
      check(!response.message.at("error").get<std::string>().empty(), "an error response says why");
      return true;
    }
    if (op == "hello") {
      for (double q : joints_from_response(response.message)) check(std::isfinite(q), "finite joint");
    } else if (op == "move") {
      const MoveResponse move = move_response_from_json(response.message);
      for (double q : move.reported_rad) check(std::isfinite(q), "finite joint");
      check(std::isfinite(move.path_length_rad) && move.path_length_rad >= 0, "path_length_rad >= 0");
    } else if (op == "scan") {
      const ScanResponse scan = scan_response_from_json(response.message);
      for (double q : scan.joint_rad) check(std::isfinite(q), "finite joint");
      check(std::isfinite(scan.range_scale_m) && scan.range_scale_m > 0, "range_scale_m > 0");
      check(!scan.png.empty(), "png named");
      check(scan.X_WS.matrix().allFinite(), "finite scanner pose");
    } else if (op == "relocate") {
      const RelocateResponse relocate = relocate_response_from_json(response.message);
      for (double q : relocate.reported_rad) check(std::isfinite(q), "finite joint");
      check(relocate.X_WB.matrix().allFinite(), "finite base pose");
      const double duration_s = relocate.duration_s.value_or(0.0);
      check(std::isfinite(duration_s) && duration_s >= 0, "duration_s >= 0");
    }
  } catch (const InputError&) {
    return false;
  }
  return true;
}

}  // namespace insitu::fuzz
