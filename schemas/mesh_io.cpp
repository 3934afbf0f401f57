#include "schemas/mesh_io.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "schemas/atomic_file.h"
#include "schemas/error.h"

namespace insitu {
namespace {

// ---------------------------------------------------------------------------------------------
// Common pieces: whole-file reading, lines, tokens, numbers.

std::string read_whole_file(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) throw InputError(file.string(), "", "mesh file not found");
  if (std::filesystem::is_directory(file, ec)) throw InputError(file.string(), "", "is a folder, not a mesh file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "", "cannot open mesh file");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(file.string(), "", "read error");
  return bytes;
}

std::string line_field(int line) { return "line " + std::to_string(line); }

/// Splits a text into lines ('\n', with a trailing '\r' removed), counting them from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  bool next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    const std::size_t end = text_.find('\n', pos_);
    const std::size_t stop = end == std::string_view::npos ? text_.size() : end;
    *line = text_.substr(pos_, stop - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = end == std::string_view::npos ? text_.size() : end + 1;
    ++line_number_;
    return true;
  }
  int line_number() const { return line_number_; }
  std::size_t offset() const { return pos_; }  ///< byte offset just after the last line read

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_number_ = 0;
};

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

/// Takes the next whitespace-separated token off the front of `rest`; false if none is left.
bool next_token(std::string_view* rest, std::string_view* token) {
  std::size_t i = 0;
  while (i < rest->size() && is_space((*rest)[i])) ++i;
  if (i == rest->size()) { *rest = {}; return false; }
  std::size_t j = i;
  while (j < rest->size() && !is_space((*rest)[j])) ++j;
  *token = rest->substr(i, j - i);
  rest->remove_prefix(j);
  return true;
}

std::string_view strip_comment(std::string_view line, char mark) {
  const std::size_t hash = line.find(mark);
  return hash == std::string_view::npos ? line : line.substr(0, hash);
}

bool parse_double(std::string_view s, double* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

bool parse_int(std::string_view s, std::int64_t* out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

/// What every reader produces before scaling and conversion: vertices (3 per vertex) and
/// triangles (3 indices per triangle, already checked against the vertex count).
struct RawMesh {
  std::vector<double> xyz;
  std::vector<std::int32_t> triangles;
  std::size_t num_vertices() const { return xyz.size() / 3; }
};

/// Fans a polygon (i0, i1, ..., ik) into triangles (i0, ij, ij+1).
void fan(const std::vector<std::int32_t>& polygon, std::vector<std::int32_t>* triangles) {
  for (std::size_t j = 1; j + 1 < polygon.size(); ++j) {
    triangles->push_back(polygon[0]);
    triangles->push_back(polygon[j]);
    triangles->push_back(polygon[j + 1]);
  }
}

TriangleMesh finish(const std::filesystem::path& file, const RawMesh& raw, double scale) {
  if (raw.triangles.empty()) throw InputError(file.string(), "", "mesh has no triangles");
  TriangleMesh mesh;
  const Eigen::Index nv = static_cast<Eigen::Index>(raw.num_vertices());
  mesh.vertices.resize(3, nv);
  for (Eigen::Index i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) {
      const float value = static_cast<float>(raw.xyz[3 * i + k] * scale);
      if (!std::isfinite(value)) {
        throw InputError(file.string(), "vertex " + std::to_string(i),
                         "coordinate out of range after scaling by " + std::to_string(scale));
      }
      mesh.vertices(k, i) = value;
    }
  }
  const Eigen::Index nt = static_cast<Eigen::Index>(raw.triangles.size() / 3);
  mesh.triangles.resize(3, nt);
  std::memcpy(mesh.triangles.data(), raw.triangles.data(), raw.triangles.size() * sizeof(std::int32_t));
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ply_type_from_name(std::string_view name, PlyType* type) {
  static const std::pair<std::string_view, PlyType> kNames[] = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},      {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},    {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16},  {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},    {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [n, t] : kNames) {
    if (n == name) { *type = t; return true; }
  }
  return false;
}

std::size_t ply_type_size(PlyType type) {
  switch (type) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool ply_type_is_integer(PlyType type) { return type != PlyType::kFloat32 && type != PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  ///< the value type (the item type of a list)
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> properties;
  int header_line = 0;
};

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t body_offset = 0;  ///< first byte after "end_header\n"
  int body_line = 1;            ///< line number of the body's first line (ascii)
};

PlyHeader parse_ply_header(const std::filesystem::path& file, std::string_view bytes) {
  LineReader lines(bytes);
  std::string_view line;
  if (!lines.next(&line) || line != "ply") throw InputError(file.string(), "line 1", "not a PLY file (no 'ply' magic)");
  if (bytes.find("\nend_header") == std::string_view::npos) {
    throw InputError(file.string(), "header", "file ends before end_header");
  }
  PlyHeader header;
  bool have_format = false;
  while (true) {
    if (!lines.next(&line)) throw InputError(file.string(), "header", "file ends before end_header");
    const std::string field = line_field(lines.line_number());
    std::string_view rest = line, keyword;
    if (!next_token(&rest, &keyword)) continue;
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "end_header") break;
    std::vector<std::string_view> words;
    for (std::string_view w; next_token(&rest, &w);) words.push_back(w);
    if (keyword == "format") {
      if (words.size() != 2) throw InputError(file.string(), field, "expected 'format TYPE 1.0'");
      if (words[0] == "ascii") header.format = PlyFormat::kAscii;
      else if (words[0] == "binary_little_endian") header.format = PlyFormat::kBinaryLittleEndian;
      else if (words[0] == "binary_big_endian") header.format = PlyFormat::kBinaryBigEndian;
      else throw InputError(file.string(), field, "unknown PLY format '" + std::string(words[0]) + "'");
      have_format = true;
    } else if (keyword == "element") {
      std::int64_t count = 0;
      if (words.size() != 2 || !parse_int(words[1], &count) || count < 0) {
        throw InputError(file.string(), field, "expected 'element NAME COUNT'");
      }
      header.elements.push_back({std::string(words[0]), count, {}, lines.line_number()});
    } else if (keyword == "property") {
      if (header.elements.empty()) throw InputError(file.string(), field, "property before any element");
      PlyProperty p;
      if (!words.empty() && words[0] == "list") {
        if (words.size() != 4 || !ply_type_from_name(words[1], &p.count_type) ||
            !ply_type_from_name(words[2], &p.type) || !ply_type_is_integer(p.count_type)) {
          throw InputError(file.string(), field, "expected 'property list COUNT_TYPE ITEM_TYPE NAME'");
        }
        p.is_list = true;
        p.name = words[3];
      } else {
        if (words.size() != 2 || !ply_type_from_name(words[0], &p.type)) {
          throw InputError(file.string(), field, "expected 'property TYPE NAME'");
        }
        p.name = words[1];
      }
      header.elements.back().properties.push_back(std::move(p));
    } else {
      throw InputError(file.string(), field, "unknown PLY header keyword '" + std::string(keyword) + "'");
    }
  }
  if (!have_format) throw InputError(file.string(), "header", "no format line");
  header.body_offset = lines.offset();
  header.body_line = lines.line_number() + 1;
  return header;
}

/// Reads PLY body values one at a time, ascii or binary, with bounds checks. `where()` names
/// the position for messages: "line N" (ascii) or "element NAME" (binary).
class PlyBodyReader {
 public:
  PlyBodyReader(const std::filesystem::path& file, std::string_view body, PlyFormat format, int first_line)
      : file_(file), body_(body), format_(format), lines_(body), line_offset_(first_line - 1) {}

  void begin_element(const PlyElement& element) { element_ = &element; }

  /// Reads one value of `type` as a double; false at the end of the data.
  bool read_double(PlyType type, double* value) {
    if (format_ == PlyFormat::kAscii) {
      std::string_view token;
      if (!next_ascii_token(&token)) return false;
      if (!parse_double(token, value)) throw error("'" + std::string(token) + "' is not a number");
      return true;
    }
    return read_binary(type, value, nullptr);
  }

  /// Reads one integer value of `type`; false at the end of the data.
  bool read_int(PlyType type, std::int64_t* value) {
    if (format_ == PlyFormat::kAscii) {
      std::string_view token;
      if (!next_ascii_token(&token)) return false;
      if (!parse_int(token, value)) {
        double d = 0.0;  // some writers print integral values as "3.0"
        if (!parse_double(token, &d) || d != std::floor(d) || std::abs(d) > 9e15) {
          throw error("'" + std::string(token) + "' is not an integer");
        }
        *value = static_cast<std::int64_t>(d);
      }
      return true;
    }
    return read_binary(type, nullptr, value);
  }

  std::string where() const {
    if (format_ == PlyFormat::kAscii) return line_field(lines_.line_number() + line_offset_);
    return "element " + (element_ ? element_->name : std::string("?"));
  }
  InputError error(const std::string& message) const { return InputError(file_.string(), where(), message); }

 private:
  bool next_ascii_token(std::string_view* token) {
    while (!next_token(&rest_, token)) {
      if (!lines_.next(&rest_)) return false;
    }
    return true;
  }

  template <typename T>
  T load(std::size_t n) {
    std::array<unsigned char, 8> raw{};
    std::memcpy(raw.data(), body_.data() + pos_, n);
    const bool swap = (format_ == PlyFormat::kBinaryBigEndian) != (std::endian::native == std::endian::big);
    if (swap) std::reverse(raw.begin(), raw.begin() + static_cast<std::ptrdiff_t>(n));
    T v;
    std::memcpy(&v, raw.data(), sizeof(T));
    return v;
  }

  bool read_binary(PlyType type, double* as_double, std::int64_t* as_int) {
    const std::size_t n = ply_type_size(type);
    if (body_.size() - pos_ < n) return false;
    double d = 0.0;
    std::int64_t i = 0;
    switch (type) {
      case PlyType::kInt8: i = load<std::int8_t>(1); d = static_cast<double>(i); break;
      case PlyType::kUint8: i = load<std::uint8_t>(1); d = static_cast<double>(i); break;
      case PlyType::kInt16: i = load<std::int16_t>(2); d = static_cast<double>(i); break;
      case PlyType::kUint16: i = load<std::uint16_t>(2); d = static_cast<double>(i); break;
      case PlyType::kInt32: i = load<std::int32_t>(4); d = static_cast<double>(i); break;
      case PlyType::kUint32: i = load<std::uint32_t>(4); d = static_cast<double>(i); break;
      case PlyType::kFloat32: d = load<float>(4); break;
      case PlyType::kFloat64: d = load<double>(8); break;
    }
    pos_ += n;
    if (as_double) *as_double = d;
    if (as_int) {
      if (!ply_type_is_integer(type)) {
        if (!std::isfinite(d) || d != std::floor(d) || std::abs(d) > 9e15) throw error("non-integer index");
        i = static_cast<std::int64_t>(d);
      }
      *as_int = i;
    }
    return true;
  }

  const std::filesystem::path& file_;
  std::string_view body_;
  PlyFormat format_;
  std::size_t pos_ = 0;  // binary
  LineReader lines_;     // ascii
  std::string_view rest_;
  int line_offset_;
  const PlyElement* element_ = nullptr;
};

/// What load_mesh and load_ply_points want from a PLY file.
struct PlyContent {
  RawMesh mesh;                        ///< xyz and (if faces were wanted) triangles
  std::vector<double> normals;         ///< 3 per vertex, if the vertex has nx ny nz
  std::vector<std::uint16_t> counts;   ///< if the vertex has scan_count
  bool has_faces = false;
};

PlyContent read_ply(const std::filesystem::path& file, std::string_view bytes, bool want_faces) {
  const PlyHeader header = parse_ply_header(file, bytes);
  PlyBodyReader reader(file, bytes.substr(header.body_offset), header.format, header.body_line);
  PlyContent out;
  const PlyElement* vertex_element = nullptr;
  for (const PlyElement& e : header.elements) {
    if (e.name == "vertex") vertex_element = &e;
  }
  if (!vertex_element) throw InputError(file.string(), "header", "no 'vertex' element");
  const std::int64_t num_vertices = vertex_element->count;
  if (num_vertices > std::numeric_limits<std::int32_t>::max()) {
    throw InputError(file.string(), "element vertex", "too many vertices");
  }

  for (const PlyElement& e : header.elements) {
    reader.begin_element(e);
    const std::string element_field = "element " + e.name;
    // Which property fills which slot: 0..2 xyz, 3..5 normal, 6 scan_count, 7 face list.
    std::vector<int> slot(e.properties.size(), -1);
    bool is_vertex = &e == vertex_element;
    bool is_face = e.name == "face" && want_faces;
    int found_xyz = 0, found_normal = 0;
    bool found_count = false, found_list = false;
    for (std::size_t j = 0; j < e.properties.size(); ++j) {
      const PlyProperty& p = e.properties[j];
      if (is_vertex && !p.is_list) {
        static const char* kNames[] = {"x", "y", "z", "nx", "ny", "nz", "scan_count"};
        for (int s = 0; s < 7; ++s) {
          if (p.name == kNames[s]) {
            slot[j] = s;
            if (s < 3) ++found_xyz;
            else if (s < 6) ++found_normal;
            else found_count = true;
          }
        }
      }
      if (is_face && p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index") && !found_list) {
        if (!ply_type_is_integer(p.type)) {
          throw InputError(file.string(), element_field, "face indices must be of an integer type");
        }
        slot[j] = 7;
        found_list = true;
      }
    }
    if (is_vertex && found_xyz != 3) throw InputError(file.string(), element_field, "needs properties x, y and z");
    const bool keep_normals = is_vertex && found_normal == 3;
    if (is_vertex) {
      out.mesh.xyz.assign(3 * static_cast<std::size_t>(e.count), 0.0);
      if (keep_normals) out.normals.assign(3 * static_cast<std::size_t>(e.count), 0.0);
      if (found_count) out.counts.assign(static_cast<std::size_t>(e.count), 0);
    }
    if (is_face && found_list) out.has_faces = true;

    std::vector<std::int32_t> polygon;
    for (std::int64_t i = 0; i < e.count; ++i) {
      const auto truncated = [&] {
        return reader.error("file ends in " + e.name + " " + std::to_string(i) + " of " + std::to_string(e.count));
      };
      for (std::size_t j = 0; j < e.properties.size(); ++j) {
        const PlyProperty& p = e.properties[j];
        if (p.is_list) {
          std::int64_t n = 0;
          if (!reader.read_int(p.count_type, &n)) throw truncated();
          if (n < 0) throw reader.error("negative list length in " + e.name + " " + std::to_string(i));
          if (slot[j] == 7) {
            if (n < 3) throw reader.error("face " + std::to_string(i) + " has fewer than 3 vertices");
            polygon.clear();
            for (std::int64_t k = 0; k < n; ++k) {
              std::int64_t index = 0;
              if (!reader.read_int(p.type, &index)) throw truncated();
              if (index < 0 || index >= num_vertices) {
                throw reader.error("face " + std::to_string(i) + ": vertex index " + std::to_string(index) +
                                   " out of range [0, " + std::to_string(num_vertices) + ")");
              }
              polygon.push_back(static_cast<std::int32_t>(index));
            }
            fan(polygon, &out.mesh.triangles);
          } else {
            double ignored = 0.0;
            for (std::int64_t k = 0; k < n; ++k) {
              if (!reader.read_double(p.type, &ignored)) throw truncated();
            }
          }
          continue;
        }
        double value = 0.0;
        if (!reader.read_double(p.type, &value)) throw truncated();
        const int s = slot[j];
        if (s < 0) continue;
        if (s < 6 && !std::isfinite(value)) {
          throw reader.error("non-finite " + p.name + " in vertex " + std::to_string(i));
        }
        if (s < 3) out.mesh.xyz[3 * i + s] = value;
        else if (s < 6) { if (keep_normals) out.normals[3 * i + (s - 3)] = value; }
        else out.counts[i] = static_cast<std::uint16_t>(std::clamp(value, 0.0, 65535.0));
      }
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// OBJ

RawMesh read_obj(const std::filesystem::path& file, std::string_view text) {
  RawMesh raw;
  LineReader lines(text);
  std::string_view line;
  std::vector<std::int32_t> polygon;
  while (lines.next(&line)) {
    std::string_view rest = strip_comment(line, '#'), keyword;
    if (!next_token(&rest, &keyword)) continue;
    const auto error = [&](const std::string& message) {
      return InputError(file.string(), line_field(lines.line_number()), message);
    };
    if (keyword == "v") {
      std::array<double, 7> v{};
      int n = 0;
      for (std::string_view token; n < 7 && next_token(&rest, &token); ++n) {
        if (!parse_double(token, &v[n])) throw error("'" + std::string(token) + "' is not a number");
      }
      if (n < 3) throw error("a vertex needs x y z");
      // "v x y z w" is homogeneous; "v x y z r g b" (six numbers) carries a colour.
      if (n == 4 && v[3] != 0.0 && v[3] != 1.0) { v[0] /= v[3]; v[1] /= v[3]; v[2] /= v[3]; }
      for (int k = 0; k < 3; ++k) {
        if (!std::isfinite(v[k])) throw error("non-finite vertex coordinate");
        raw.xyz.push_back(v[k]);
      }
    } else if (keyword == "f") {
      polygon.clear();
      const std::int64_t nv = static_cast<std::int64_t>(raw.num_vertices());
      for (std::string_view token; next_token(&rest, &token);) {
        const std::string_view index_text = token.substr(0, token.find('/'));  // v, v/vt, v//vn, v/vt/vn
        std::int64_t index = 0;
        if (!parse_int(index_text, &index) || index == 0) {
          throw error("'" + std::string(token) + "' is not a vertex reference");
        }
        const std::int64_t resolved = index > 0 ? index - 1 : nv + index;  // negative: relative to the end
        if (resolved < 0 || resolved >= nv) {
          throw error("vertex index " + std::to_string(index) + " out of range (" + std::to_string(nv) +
                      " vertices defined so far)");
        }
        polygon.push_back(static_cast<std::int32_t>(resolved));
      }
      if (polygon.size() < 3) throw error("a face needs at least 3 vertices");
      fan(polygon, &raw.triangles);
    }
    // vt, vn, vp, o, g, s, l, p, usemtl, mtllib, ...: not geometry we need.
  }
  return raw;
}

// ---------------------------------------------------------------------------------------------
// STL

/// Merges bit-identical vertices: STL stores every triangle's corners separately.
class VertexWelder {
 public:
  explicit VertexWelder(RawMesh* raw) : raw_(raw) {}
  std::int32_t add(double x, double y, double z) {
    const Key key{x + 0.0, y + 0.0, z + 0.0};  // + 0.0 turns -0 into +0
    const auto [it, inserted] = index_.try_emplace(key, static_cast<std::int32_t>(raw_->num_vertices()));
    if (inserted) { raw_->xyz.push_back(key[0]); raw_->xyz.push_back(key[1]); raw_->xyz.push_back(key[2]); }
    return it->second;
  }

 private:
  using Key = std::array<double, 3>;
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = 0x9E3779B97F4A7C15ull;
      for (double d : k) {
        h ^= std::bit_cast<std::uint64_t>(d) + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
      }
      return static_cast<std::size_t>(h);
    }
  };
  RawMesh* raw_;
  std::unordered_map<Key, std::int32_t, KeyHash> index_;
};

RawMesh read_stl_binary(const std::filesystem::path& file, std::string_view bytes, std::uint32_t n) {
  RawMesh raw;
  VertexWelder welder(&raw);
  const auto load_float = [&](std::size_t offset) {
    std::array<unsigned char, 4> b{};
    std::memcpy(b.data(), bytes.data() + offset, 4);
    if constexpr (std::endian::native == std::endian::big) std::reverse(b.begin(), b.end());
    return std::bit_cast<float>(b);
  };
  for (std::uint32_t t = 0; t < n; ++t) {
    const std::size_t base = 84 + 50 * static_cast<std::size_t>(t) + 12;  // skip the facet normal
    std::array<std::int32_t, 3> corner{};
    for (int c = 0; c < 3; ++c) {
      const double x = load_float(base + 12 * c), y = load_float(base + 12 * c + 4), z = load_float(base + 12 * c + 8);
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
        throw InputError(file.string(), "facet " + std::to_string(t), "non-finite vertex coordinate");
      }
      corner[c] = welder.add(x, y, z);
    }
    raw.triangles.insert(raw.triangles.end(), corner.begin(), corner.end());
  }
  return raw;
}

RawMesh read_stl_ascii(const std::filesystem::path& file, std::string_view text) {
  RawMesh raw;
  VertexWelder welder(&raw);
  LineReader lines(text);
  std::string_view line;
  std::vector<std::int32_t> polygon;
  bool in_loop = false;
  int loop_line = 0;
  while (lines.next(&line)) {
    std::string_view rest = line, keyword;
    if (!next_token(&rest, &keyword)) continue;
    const std::string field = line_field(lines.line_number());
    if (keyword == "outer") {
      if (in_loop) throw InputError(file.string(), field, "'outer loop' inside a loop");
      in_loop = true;
      loop_line = lines.line_number();
      polygon.clear();
    } else if (keyword == "vertex") {
      if (!in_loop) throw InputError(file.string(), field, "'vertex' outside 'outer loop'");
      std::array<double, 3> v{};
      for (int k = 0; k < 3; ++k) {
        std::string_view token;
        if (!next_token(&rest, &token) || !parse_double(token, &v[k])) {
          throw InputError(file.string(), field, "a vertex needs three numbers");
        }
        if (!std::isfinite(v[k])) throw InputError(file.string(), field, "non-finite vertex coordinate");
      }
      polygon.push_back(welder.add(v[0], v[1], v[2]));
    } else if (keyword == "endloop") {
      if (!in_loop) throw InputError(file.string(), field, "'endloop' without 'outer loop'");
      if (polygon.size() < 3) throw InputError(file.string(), field, "a facet needs at least 3 vertices");
      fan(polygon, &raw.triangles);
      in_loop = false;
    }
    // solid, facet normal, endfacet, endsolid: structure only.
  }
  if (in_loop) throw InputError(file.string(), line_field(loop_line), "file ends inside this facet's loop");
  return raw;
}

RawMesh read_stl(const std::filesystem::path& file, std::string_view bytes) {
  if (bytes.size() >= 84) {
    std::uint32_t n = 0;
    std::array<unsigned char, 4> b{};
    std::memcpy(b.data(), bytes.data() + 80, 4);
    if constexpr (std::endian::native == std::endian::big) std::reverse(b.begin(), b.end());
    n = std::bit_cast<std::uint32_t>(b);
    // A binary file's size is exact; an ascii file can begin with "solid" and so can a
    // binary header, so the size decides first.
    if (bytes.size() == 84 + 50 * static_cast<std::uint64_t>(n)) return read_stl_binary(file, bytes, n);
  }
  // Ascii if it says so and looks like text: binary facets almost always hold zero bytes.
  std::string_view rest = bytes, first;
  const bool has_nul = bytes.substr(0, 4096).find('\0') != std::string_view::npos;
  if (next_token(&rest, &first) && first == "solid" && !has_nul) return read_stl_ascii(file, bytes);
  if (bytes.size() < 84) throw InputError(file.string(), "header", "too short for a binary STL and not ascii");
  std::uint32_t n = 0;
  std::memcpy(&n, bytes.data() + 80, 4);
  throw InputError(file.string(), "facets",
                   "binary STL of " + std::to_string(bytes.size()) + " bytes, but its header declares " +
                       std::to_string(n) + " facets (" + std::to_string(84 + 50 * static_cast<std::uint64_t>(n)) +
                       " bytes): truncated or corrupt");
}

// ---------------------------------------------------------------------------------------------
// OFF

RawMesh read_off(const std::filesystem::path& file, std::string_view text) {
  LineReader lines(text);
  std::string_view line;
  // The next non-empty line with comments removed; false at the end of the file.
  const auto next_content = [&](std::string_view* content) {
    while (lines.next(&line)) {
      std::string_view rest = strip_comment(line, '#'), probe = rest, token;
      if (next_token(&probe, &token)) { *content = rest; return true; }
    }
    return false;
  };
  std::string_view content, token;
  if (!next_content(&content) || !next_token(&content, &token) || token.size() < 3 ||
      token.substr(token.size() - 3) != "OFF") {
    throw InputError(file.string(), "line 1", "not an OFF file (no 'OFF' header)");
  }
  if (token.find('4') != std::string_view::npos || token.find('n') != std::string_view::npos) {
    throw InputError(file.string(), line_field(lines.line_number()), "only 3-D OFF files are supported");
  }
  // The counts may follow the keyword on the same line or come on the next.
  std::array<std::int64_t, 2> counts{};
  for (int k = 0; k < 2; ++k) {
    while (!next_token(&content, &token)) {
      if (!next_content(&content)) throw InputError(file.string(), "header", "file ends before the vertex/face counts");
    }
    if (!parse_int(token, &counts[k]) || counts[k] < 0) {
      throw InputError(file.string(), line_field(lines.line_number()), "expected vertex and face counts");
    }
  }
  const std::int64_t nv = counts[0], nf = counts[1];
  RawMesh raw;
  raw.xyz.reserve(3 * static_cast<std::size_t>(std::min<std::int64_t>(nv, 1 << 24)));
  for (std::int64_t i = 0; i < nv; ++i) {
    if (!next_content(&content)) {
      throw InputError(file.string(), "vertices", "file ends after " + std::to_string(i) + " of " + std::to_string(nv) + " vertices");
    }
    for (int k = 0; k < 3; ++k) {
      double value = 0.0;
      if (!next_token(&content, &token) || !parse_double(token, &value)) {
        throw InputError(file.string(), line_field(lines.line_number()), "a vertex needs three numbers");
      }
      if (!std::isfinite(value)) throw InputError(file.string(), line_field(lines.line_number()), "non-finite vertex coordinate");
      raw.xyz.push_back(value);
    }
  }
  std::vector<std::int32_t> polygon;
  for (std::int64_t i = 0; i < nf; ++i) {
    if (!next_content(&content)) {
      throw InputError(file.string(), "faces", "file ends after " + std::to_string(i) + " of " + std::to_string(nf) + " faces");
    }
    const std::string field = line_field(lines.line_number());
    std::int64_t n = 0;
    if (!next_token(&content, &token) || !parse_int(token, &n) || n < 3) {
      throw InputError(file.string(), field, "a face needs a vertex count of at least 3");
    }
    polygon.clear();
    for (std::int64_t k = 0; k < n; ++k) {
      std::int64_t index = 0;
      if (!next_token(&content, &token) || !parse_int(token, &index)) {
        throw InputError(file.string(), field, "expected " + std::to_string(n) + " vertex indices");
      }
      if (index < 0 || index >= nv) {
        throw InputError(file.string(), field, "vertex index " + std::to_string(index) + " out of range [0, " + std::to_string(nv) + ")");
      }
      polygon.push_back(static_cast<std::int32_t>(index));
    }
    fan(polygon, &raw.triangles);  // anything after the indices is a colour: ignored
  }
  return raw;
}

// ---------------------------------------------------------------------------------------------
// Writing

template <typename T>
void put_le(std::string* out, T value) {
  std::array<char, sizeof(T)> b;
  std::memcpy(b.data(), &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(b.begin(), b.end());
  out->append(b.data(), b.size());
}

}  // namespace

TriangleMesh load_mesh(const std::filesystem::path& file, double scale) {
  const std::string extension = lower(file.extension().string());
  if (extension != ".ply" && extension != ".obj" && extension != ".stl" && extension != ".off") {
    throw InputError(file.string(), "", "unknown mesh format '" + file.extension().string() +
                                            "' (expected .ply, .obj, .stl or .off)");
  }
  const std::string bytes = read_whole_file(file);
  RawMesh raw;
  if (extension == ".ply") raw = std::move(read_ply(file, bytes, /*want_faces=*/true).mesh);
  else if (extension == ".obj") raw = read_obj(file, bytes);
  else if (extension == ".stl") raw = read_stl(file, bytes);
  else raw = read_off(file, bytes);
  return finish(file, raw, scale);
}

PointSet load_ply_points(const std::filesystem::path& file) {
  const std::string bytes = read_whole_file(file);
  const PlyContent content = read_ply(file, bytes, /*want_faces=*/false);
  const std::size_t n = content.mesh.num_vertices();
  PointSet points(n, !content.normals.empty(), !content.counts.empty());
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      const float value = static_cast<float>(content.mesh.xyz[3 * i + k]);
      if (!std::isfinite(value)) throw InputError(file.string(), "vertex " + std::to_string(i), "coordinate out of float range");
      points.mutable_xyz()(k, static_cast<Eigen::Index>(i)) = value;
      if (points.has_normals()) {
        points.mutable_normals()(k, static_cast<Eigen::Index>(i)) = static_cast<float>(content.normals[3 * i + k]);
      }
    }
  }
  if (points.has_counts()) points.mutable_scan_count() = content.counts;
  return points;
}

void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh) {
  const int nv = mesh.num_vertices(), nt = mesh.num_triangles();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by insitu\n";
  out += "element vertex " + std::to_string(nv) + "\nproperty float x\nproperty float y\nproperty float z\n";
  out += "element face " + std::to_string(nt) + "\nproperty list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + 12 * static_cast<std::size_t>(nv) + 13 * static_cast<std::size_t>(nt));
  for (int i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) put_le<float>(&out, mesh.vertices(k, i));
  }
  for (int t = 0; t < nt; ++t) {
    put_le<std::uint8_t>(&out, 3);
    for (int k = 0; k < 3; ++k) put_le<std::int32_t>(&out, mesh.triangles(k, t));
  }
  write_file_atomically(file, out);
}

void write_ply_points(const std::filesystem::path& file, const PointSet& points) {
  const std::size_t n = points.size();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by insitu\n";
  out += "element vertex " + std::to_string(n) + "\nproperty float x\nproperty float y\nproperty float z\n";
  if (points.has_normals()) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (points.has_counts()) out += "property ushort scan_count\n";
  out += "end_header\n";
  out.reserve(out.size() + n * (12 + (points.has_normals() ? 12 : 0) + (points.has_counts() ? 2 : 0)));
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index c = static_cast<Eigen::Index>(i);
    for (int k = 0; k < 3; ++k) put_le<float>(&out, points.xyz()(k, c));
    if (points.has_normals()) {
      for (int k = 0; k < 3; ++k) put_le<float>(&out, points.normals()(k, c));
    }
    if (points.has_counts()) put_le<std::uint16_t>(&out, points.scan_count()[i]);
  }
  write_file_atomically(file, out);
}

}  // namespace insitu
