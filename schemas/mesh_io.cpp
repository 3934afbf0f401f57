#include "schemas/mesh_io.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <system_error>
#include <unordered_map>
#include <utility>
#include <vector>

#include <assimp/BaseImporter.h>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "schemas/atomic_file.h"
#include "schemas/error.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;

// What assimp does after reading a mesh file: ValidateDataStructure only, assimp checking its
// own result (face indices in range, the node graph, array sizes) before we read it, a first
// guard against hostile files.
// Not Triangulate: in assimp 5.2 it aborts the process (an ai_assert) on a mesh whose
// primitive-type flags promise polygons its faces do not have, which a truncated ascii PLY
// gives; MeshBuilder fans polygons itself, as insitu's own readers did.
// Not JoinIdenticalVertices: in assimp 5.2 it merges vertices within an epsilon of the mesh's
// size (later versions merge exact copies only) and only where normals and texture coordinates
// agree too, so its result would depend on the version and on the file's normals.
// MeshBuilder merges by position, exactly, instead.
constexpr unsigned kMeshSteps = aiProcess_ValidateDataStructure;

// The formats insitu lets assimp read: the contract's four, glTF and COLLADA. assimp 5.2 has
// some sixty readers and, when the reader of a file's extension declines it, tries every
// other one that recognises the bytes; the rarely used ones are where hostile files found
// faults (mesh_fuzz: a Quick3D file named .gltf made one allocate terabytes). So every other
// reader is unregistered from each Importer.
constexpr std::array<std::string_view, 7> kFormats = {"ply", "obj", "stl", "off", "gltf", "glb", "dae"};

/// An assimp Importer with the readers of kFormats only.
class MeshImporter {
 public:
  MeshImporter() {
    for (std::size_t i = importer_.GetImporterCount(); i-- > 0;) {
      Assimp::BaseImporter* reader = importer_.GetImporter(i);
      std::set<std::string> extensions;
      reader->GetExtensionList(extensions);
      const bool wanted = std::any_of(extensions.begin(), extensions.end(), [](const std::string& e) {
        return std::find(kFormats.begin(), kFormats.end(), e) != kFormats.end();
      });
      // Unregistering hands the reader back: it is deleted with this object.
      if (!wanted && importer_.UnregisterLoader(reader) == AI_SUCCESS) removed_.emplace_back(reader);
    }
  }
  Assimp::Importer* get() { return &importer_; }

 private:
  std::vector<std::unique_ptr<Assimp::BaseImporter>> removed_;  // destroyed after importer_
  Assimp::Importer importer_;
};

void check_is_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw InputError(file.string(), "", "mesh file not found");
  if (fs::is_directory(file, ec)) throw InputError(file.string(), "", "is a folder, not a mesh file");
}

std::string assimp_error(const Assimp::Importer& importer) {
  const std::string reason = importer.GetErrorString();
  return "assimp: " + (reason.empty() ? std::string("cannot read the file") : reason);
}

/// assimp 5.2's PLY reader takes its magic from the first line of its line reader, which skips
/// from a leading '\n', '\r', '\0' or '\f' to the next '\n': so "\0junk\nply..." is read as PLY
/// (mesh_fuzz: a hang on a header without end_header), past every check here, which looks at
/// the first bytes. Such bytes are refused. A no-op on bytes that do not begin with a line end.
void refuse_ply_after_line_end(std::string_view bytes, const std::string& name) {
  if (bytes.empty() ||
      (bytes[0] != '\n' && bytes[0] != '\r' && bytes[0] != '\0' && bytes[0] != '\f')) {
    return;
  }
  const std::size_t feed = bytes.find('\n');
  if (feed == std::string_view::npos || bytes.size() - feed - 1 < 3) return;
  std::string magic(bytes.substr(feed + 1, 3));
  for (char& c : magic) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (magic == "ply") {
    throw InputError(name, "header",
                     "PLY magic after a leading line-end byte (assimp 5.2 skips to it)");
  }
}

/// assimp 5.2's PLY reader loops forever on a header that has no end_header line: its header
/// loop ignores the end of the data. It reads every file whose first three bytes are "ply" in
/// any case (its magic test), so such a file is refused here, before assimp sees it.
void refuse_ply_without_end_header(std::string_view bytes, const std::string& name) {
  if (bytes.size() < 3 || std::tolower(static_cast<unsigned char>(bytes[0])) != 'p' ||
      std::tolower(static_cast<unsigned char>(bytes[1])) != 'l' ||
      std::tolower(static_cast<unsigned char>(bytes[2])) != 'y') {
    return;
  }
  // The keyword must begin a line (after blanks) and end at a blank or a line end, as assimp's
  // header loop matches it ("end_headerX" does not end the header). A line begins after '\n'
  // only: at a '\r', assimp's line reader skips everything up to the next '\n', so
  // "x\rend_header\n" hides the keyword (mesh_fuzz: a hang, or a read past its buffer).
  constexpr std::string_view kEnd = "end_header";
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\f'; };
  for (std::size_t at = bytes.find(kEnd); at != std::string_view::npos; at = bytes.find(kEnd, at + 1)) {
    std::size_t i = at;
    while (i > 0 && blank(bytes[i - 1])) --i;
    const std::size_t after = at + kEnd.size();
    const bool ends = after == bytes.size() || blank(bytes[after]) || bytes[after] == '\n' ||
                      bytes[after] == '\r' || bytes[after] == '\0';
    if (i > 0 && bytes[i - 1] == '\n' && ends) {
      // assimp's line reader ends a line at '\0' and '\f' too, and then skips to the next '\n'
      // as after a '\r'; a header is text whose lines end in "\n" or "\r\n", so anything else
      // is refused rather than left to hide the keyword (mesh_fuzz: a hang).
      for (std::size_t c = 0; c < i; ++c) {
        if (bytes[c] == '\0' || bytes[c] == '\f' || (bytes[c] == '\r' && bytes[c + 1] != '\n')) {
          throw InputError(name, "header",
                           "PLY header with a NUL, a form feed or a carriage return not before a "
                           "line feed (assimp 5.2 would skip past its end_header)");
        }
      }
      return;
    }
  }
  throw InputError(name, "header", "PLY header without an end_header line");
}

/// assimp 5.2's PLY reader sizes a mesh's vertex arrays by the first "vertex" element of the
/// header and its face array by the first "face" or "tristrips" element, then writes every
/// later element of the same kind into those arrays by its own record index, with no bound:
/// a second vertex element longer than the first writes past the heap block (mesh_fuzz found
/// it: the corruption aborted later runs inside ASan's allocator, since assimp is not
/// instrumented). assimp takes a line for an element when its first word is "element" or
/// "comment" and its second the kind ("comment vertex 8" declares 8 vertices). A header with a
/// second non-empty element of a kind is refused here, before assimp sees it; its records
/// could not be read anyway, insitu reading one mesh a file. No-op unless `bytes` begins with
/// "ply" in any case, as assimp's magic test; call after refuse_ply_without_end_header.
void refuse_ply_repeated_elements(std::string_view bytes, const std::string& name) {
  if (bytes.size() < 3 || std::tolower(static_cast<unsigned char>(bytes[0])) != 'p' ||
      std::tolower(static_cast<unsigned char>(bytes[1])) != 'l' ||
      std::tolower(static_cast<unsigned char>(bytes[2])) != 'y') {
    return;
  }
  // assimp's tokens: a word ends at a blank, a line end, '\f' or '\0'.
  const auto ends_word = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\0';
  };
  const auto take = [&](std::string_view& line, std::string_view word) {
    if (line.substr(0, word.size()) != word ||
        (line.size() > word.size() && !ends_word(line[word.size()]))) {
      return false;
    }
    line.remove_prefix(std::min(line.size(), word.size()));
    return true;
  };
  const auto skip_blanks = [](std::string_view& line) {
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
  };
  int vertex_elements = 0, face_elements = 0;
  for (std::size_t at = 0; at < bytes.size();) {
    std::size_t stop = bytes.find_first_of("\r\n", at);
    if (stop == std::string_view::npos) stop = bytes.size();
    std::string_view line = bytes.substr(at, stop - at);
    at = stop + 1;
    skip_blanks(line);
    if (take(line, "end_header")) return;
    if (!take(line, "element") && !take(line, "comment")) continue;
    skip_blanks(line);
    int* kind = nullptr;
    std::string_view what;
    if (take(line, "vertex")) {
      kind = &vertex_elements, what = "vertex";
    } else if (take(line, "face") || take(line, "tristrips")) {
      kind = &face_elements, what = "face or tristrips";
    } else {
      continue;
    }
    skip_blanks(line);
    // assimp's count is the leading decimal digits (none: 0); an element of 0 records writes
    // nothing.
    const std::string_view count = line.substr(0, line.find_first_not_of("0123456789"));
    if (count.find_first_not_of('0') == std::string_view::npos) continue;
    if (++*kind > 1) {
      throw InputError(name, "header",
                       "PLY header declares a second " + std::string(what) +
                           " element (assimp 5.2 writes it past the first one's arrays); insitu "
                           "reads one vertex and one face element");
    }
  }
}

/// assimp 5.2's binary PLY reader skips the first byte of the data when it is a line-end
/// character ('\n', '\r', '\0' or '\f'), which shifts every value after it (its issue 5341:
/// a mesh.ply whose first vertex begins with 0x0a reads as faces out of range). Such data is
/// rewritten before assimp sees it: a one-byte property "insitu_pad" of value 1 goes first in
/// each record of the first element, so that the data begins with 1; assimp ignores properties
/// it does not know. `bytes` comes back unchanged when it is not binary PLY, when the bug cannot
/// bite, or when the header is one assimp will refuse by itself.
/// @throws InputError when the data begins with a line-end byte and the first element has a list
///   property (its records have no fixed size to pad).
std::string pad_binary_ply(std::string bytes, const std::string& name) {
  const std::size_t end = bytes.find("end_header");
  if (bytes.rfind("ply", 0) != 0 || end == std::string::npos) return bytes;
  const std::size_t body = bytes.find('\n', end);
  if (body == std::string::npos || body + 1 >= bytes.size()) return bytes;
  const char first = bytes[body + 1];
  if (first != '\n' && first != '\r' && first != '\0' && first != '\f') return bytes;
  std::istringstream header(bytes.substr(0, end));
  std::string line, element_line;
  bool binary = false;
  std::size_t count = 0, stride = 0;
  std::size_t element_end = std::string::npos;  // where the first element's line ends
  std::size_t at = 0;
  while (std::getline(header, line)) {
    at += line.size() + 1;
    std::istringstream words(line);
    std::string word, type;
    words >> word;
    if (word == "format") {
      words >> type;
      binary = type.rfind("binary", 0) == 0;
    } else if (word == "element") {
      if (element_end != std::string::npos) break;  // the second element: done
      std::string element;
      if (!(words >> element >> count)) return bytes;
      element_end = at;
    } else if (word == "property" && element_end != std::string::npos) {
      words >> type;
      if (type == "list")
        throw InputError(name, "header",
                         "binary PLY data that begins with a line-end byte after an element with "
                         "a list (assimp 5.2 misreads it)");
      static const std::map<std::string, std::size_t> kSizes = {
          {"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},   {"short", 2},
          {"ushort", 2}, {"int16", 2}, {"uint16", 2}, {"int", 4},     {"uint", 4},
          {"int32", 4}, {"uint32", 4}, {"float", 4},  {"float32", 4}, {"double", 8},
          {"float64", 8}};
      const auto size = kSizes.find(type);
      if (size == kSizes.end()) return bytes;
      stride += size->second;
    }
  }
  const std::size_t data = body + 1;
  if (!binary || element_end == std::string::npos || stride == 0 ||
      count > (bytes.size() - data) / stride)
    return bytes;
  std::string out = bytes.substr(0, element_end) + "property uchar insitu_pad\n" +
                    bytes.substr(element_end, data - element_end);
  out.reserve(bytes.size() + count + 32);
  for (std::size_t r = 0; r < count; ++r) {
    out += '\x01';
    out.append(bytes, data + r * stride, stride);
  }
  out.append(bytes, data + count * stride, std::string::npos);
  return out;
}

/// A PLY header as assimp 5.2 reads it, for refuse_ply_counts_beyond_data: its elements in
/// order, each with the record count assimp takes and its properties' sizes in bytes.
struct PlyProperty {
  std::size_t size = 0;        // a scalar's size, or a list's item size
  std::size_t count_size = 0;  // a list's count size; 0 for a scalar
  bool count_signed = false;
};
struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

/// The element kinds assimp 5.2 knows by name (it reads the records of these only).
const std::set<std::string_view> kPlyKinds = {"vertex", "face", "tristrips", "edge", "material"};

/// The size of PLY scalar type `type` (0: not a PLY type) and whether it is a signed integer.
std::pair<std::size_t, bool> ply_type(std::string_view type) {
  static const std::map<std::string_view, std::pair<std::size_t, bool>> kTypes = {
      {"char", {1, true}},    {"int8", {1, true}},     {"uchar", {1, false}},
      {"uint8", {1, false}},  {"short", {2, true}},    {"int16", {2, true}},
      {"ushort", {2, false}}, {"uint16", {2, false}},  {"int", {4, true}},
      {"int32", {4, true}},   {"uint", {4, false}},    {"uint32", {4, false}},
      {"float", {4, false}},  {"float32", {4, false}}, {"double", {8, false}},
      {"float64", {8, false}}};
  const auto found = kTypes.find(type);
  return found == kTypes.end() ? std::pair<std::size_t, bool>{0, false} : found->second;
}

/// assimp's count of a record: the leading decimal digits of `word` (none: 0).
/// @throws InputError when they exceed assimp's 32-bit count.
std::uint64_t ply_leading_count(std::string_view word, const std::string& name) {
  std::uint64_t count = 0;
  for (std::size_t i = 0; i < word.size() && word[i] >= '0' && word[i] <= '9'; ++i) {
    count = count * 10 + static_cast<std::uint64_t>(word[i] - '0');
    if (count > std::numeric_limits<std::uint32_t>::max()) {
      throw InputError(name, "header", "PLY element count out of range");
    }
  }
  return count;
}

/// Splits `line` at blanks (' ', '\t'), as assimp's tokens.
std::vector<std::string_view> ply_words(std::string_view line) {
  std::vector<std::string_view> words;
  for (std::size_t at = 0; at < line.size();) {
    const std::size_t begin = line.find_first_not_of(" \t", at);
    if (begin == std::string_view::npos) break;
    const std::size_t end = std::min(line.find_first_of(" \t", begin), line.size());
    words.push_back(line.substr(begin, end - begin));
    at = end;
  }
  return words;
}

/// Reads the header lines after the format line up to end_header as assimp 5.2 does: an
/// "element" line, or a "comment" line outside an element's properties, opens an element
/// whose count is the leading digits of the word after a known kind (vertex, face, tristrips,
/// edge, material) or of the name itself ("element normals 9" has no records in assimp);
/// "property" lines belong to it until another kind of line ends its list (comments inside do
/// not), and assimp ignores later ones. Lines assimp reads otherwise than that, and a header
/// this reader cannot size, are refused. `*data` is where the data begins.
/// @throws InputError for them.
std::vector<PlyElement> ply_elements(std::string_view bytes, std::size_t at,
                                     const std::string& name, std::size_t* data) {
  const auto refuse = [&](const std::string& why) -> std::vector<PlyElement> {
    throw InputError(name, "header", "PLY header " + why);
  };
  std::vector<PlyElement> elements;
  bool open = false;  // the last element's property list goes on
  while (at < bytes.size()) {
    std::size_t stop = bytes.find('\n', at);
    if (stop == std::string_view::npos) return refuse("without an end_header line");
    std::string_view line = bytes.substr(at, stop - at);
    at = stop + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::vector<std::string_view> words = ply_words(line);
    if (words.empty()) {
      open = false;
      continue;
    }
    if (words[0] == "end_header") {
      *data = at;
      return elements;
    }
    if (words[0] == "comment" && open) continue;
    if (words[0] == "element" || words[0] == "comment") {
      if (words.size() < 2) continue;  // a bare comment; assimp takes no element
      if (words[1] == "TextureFile") return refuse("with a TextureFile element");
      PlyElement element;
      element.name = std::string(words[1]);
      if (kPlyKinds.count(words[1]) == 0) {
        element.count = ply_leading_count(words[1], name);
      } else if (words.size() < 3) {
        if (words[0] == "element") return refuse("with an element line without a count");
        continue;  // "comment vertex": no element
      } else {
        element.count = ply_leading_count(words[2], name);
      }
      if (words[0] == "comment" && element.count > 0) {
        return refuse("with a comment assimp 5.2 reads as an element of records");
      }
      elements.push_back(std::move(element));
      open = true;
      continue;
    }
    if (words[0] == "property") {
      if (!open) return refuse("with a property outside an element's list");
      PlyProperty property;
      if (words.size() >= 2 && words[1] == "list") {
        if (words.size() < 5) return refuse("with a list property line too short");
        const auto [count_size, count_signed] = ply_type(words[2]);
        if (count_size == 0 || words[2].rfind("float", 0) == 0 || words[2] == "double") {
          return refuse("with a list count type that is not an integer type");
        }
        property.count_size = count_size;
        property.count_signed = count_signed;
        property.size = ply_type(words[3]).first;
      } else {
        if (words.size() < 3) return refuse("with a property line too short");
        property.size = ply_type(words[1]).first;
      }
      if (property.size == 0) return refuse("with a property of an unknown type");
      elements.back().properties.push_back(property);
      continue;
    }
    open = false;  // obj_info or another line: assimp ends the element's properties
  }
  return refuse("without an end_header line");
}

/// The ASCII data from `at` as assimp 5.2 reads it: a record a line, a line ending at '\n',
/// '\r', '\0' or '\f' (a line end just after one skips to the next '\n'), the values of a
/// record of a known kind words of its line. Refuses element counts above the bytes left (a
/// record takes a line) and lists whose length (assimp reads it unbounded, whatever the count
/// type: mesh_fuzz found a 26 GB allocation) is above the bytes left.
void walk_ascii_ply(std::string_view bytes, std::size_t at, const std::vector<PlyElement>& elements,
                    const std::string& name) {
  const std::size_t left = bytes.size() - at;
  std::uint64_t records = 0;
  for (const PlyElement& e : elements) records += e.count;
  if (records > left) {
    throw InputError(name, "data",
                     "PLY header declares " + std::to_string(records) + " records, more than the " +
                         std::to_string(left) + " bytes of data");
  }
  const auto line_end = [](char c) { return c == '\n' || c == '\r' || c == '\0' || c == '\f'; };
  const auto next_line = [&](std::string_view* line) {
    if (at < bytes.size() && line_end(bytes[at])) {
      const std::size_t feed = bytes.find('\n', at);
      if (feed == std::string_view::npos) return false;
      at = feed + 1;
    }
    if (at >= bytes.size()) return false;
    std::size_t end = at;
    while (end < bytes.size() && !line_end(bytes[end])) ++end;
    *line = bytes.substr(at, end - at);
    at = end + 1;
    return true;
  };
  for (const PlyElement& e : elements) {
    const bool parsed = kPlyKinds.count(e.name) > 0 && !e.properties.empty();
    std::string_view line;
    for (std::uint64_t r = 0; r < e.count && next_line(&line); ++r) {
      if (!parsed) continue;
      const std::vector<std::string_view> words = ply_words(line);
      std::size_t w = 0;
      for (const PlyProperty& p : e.properties) {
        if (w >= words.size()) break;
        if (p.count_size == 0) {
          ++w;
          continue;
        }
        // assimp's length: a sign for a signed count type, then the leading digits.
        std::string_view word = words[w++];
        const bool negative = p.count_signed && !word.empty() && word[0] == '-';
        if (p.count_signed && !word.empty() && (word[0] == '-' || word[0] == '+')) {
          word.remove_prefix(1);
        }
        std::uint64_t length = 0;
        for (std::size_t i = 0; i < word.size() && word[i] >= '0' && word[i] <= '9'; ++i) {
          length = length * 10 + static_cast<std::uint64_t>(word[i] - '0');
          if (length > left) break;
        }
        if (negative && length > 0) {
          throw InputError(name, "element " + e.name + " record " + std::to_string(r),
                           "PLY list of negative length");
        }
        if (length > left) {
          throw InputError(name, "element " + e.name + " record " + std::to_string(r),
                           "PLY list longer than the data");
        }
        w += std::min<std::size_t>(static_cast<std::size_t>(length), words.size() - w);
      }
    }
  }
}

/// assimp 5.2's PLY reader sizes its arrays by the counts in the file before it reads the
/// data: an element's record count, and in binary data each list's length (mesh_fuzz: a list
/// length of 0x8000000c in a 568-byte file made it allocate gigabytes). So the data is walked
/// here by the header, one pass and no copies, before assimp sees it: binary data whose counts
/// or list lengths need more bytes than the file has left is refused, truncated data with it;
/// in ASCII data each record needs at least a byte, so counts above the bytes left are
/// refused. No-op unless `bytes` begins with "ply" in any case (assimp's magic test); call on
/// the bytes assimp reads, after refuse_ply_without_end_header and pad_binary_ply.
void refuse_ply_counts_beyond_data(std::string_view bytes, const std::string& name) {
  if (bytes.size() < 3 || std::tolower(static_cast<unsigned char>(bytes[0])) != 'p' ||
      std::tolower(static_cast<unsigned char>(bytes[1])) != 'l' ||
      std::tolower(static_cast<unsigned char>(bytes[2])) != 'y') {
    return;
  }
  // assimp takes the second line for the format line: "format ascii" or "format binary_*",
  // big endian when the word goes on with a 'b'.
  const std::size_t first = bytes.find('\n');
  if (first == std::string_view::npos) return;
  const std::size_t second = bytes.find('\n', first + 1);
  if (second == std::string_view::npos) return;  // no end_header: refused before
  const std::vector<std::string_view> format =
      ply_words(bytes.substr(first + 1, second - first - 1));
  if (format.size() < 2 || format[0] != "format") {
    throw InputError(name, "header", "PLY header whose second line is not its format line");
  }
  const bool binary = format[1].rfind("binary_", 0) == 0;
  if (!binary && format[1].rfind("ascii", 0) != 0) return;  // assimp refuses it
  const bool big_endian = binary && format[1].size() > 7 &&
                          (format[1][7] == 'b' || format[1][7] == 'B');
  std::size_t at = 0;
  const std::vector<PlyElement> elements =
      ply_elements(bytes, second + 1, name, &at);
  if (!binary) {
    walk_ascii_ply(bytes, at, elements, name);
    return;
  }
  // Data that begins with a line-end byte is refused after the walk (pad_binary_ply rewrote
  // what it could): assimp would skip the byte, so the walk reads a byte off what assimp reads.
  const bool line_end_first = at < bytes.size() && (bytes[at] == '\n' || bytes[at] == '\r' ||
                                                    bytes[at] == '\0' || bytes[at] == '\f');
  const auto beyond = [&](const PlyElement& e, std::uint64_t record) {
    return InputError(name, "element " + e.name + " record " + std::to_string(record),
                      "binary PLY data ends before it (truncated, or a count too large)");
  };
  for (const PlyElement& e : elements) {
    if (e.count == 0) continue;
    if (e.properties.empty()) {
      throw InputError(name, "element " + e.name,
                       "binary PLY element with records but no properties");
    }
    std::uint64_t stride = 0;
    bool lists = false;
    for (const PlyProperty& p : e.properties) {
      stride += p.count_size == 0 ? p.size : p.count_size;
      lists = lists || p.count_size != 0;
    }
    if (!lists) {
      // Fixed-size records: the whole element at once.
      if (e.count > (bytes.size() - at) / stride) {
        throw beyond(e, (bytes.size() - at) / stride);
      }
      at += static_cast<std::size_t>(e.count * stride);
      continue;
    }
    // Each record takes at least a byte, so this loop is bounded by the data's size.
    for (std::uint64_t r = 0; r < e.count; ++r) {
      for (const PlyProperty& p : e.properties) {
        const std::size_t left = bytes.size() - at;
        if (p.count_size == 0) {
          if (p.size > left) throw beyond(e, r);
          at += p.size;
          continue;
        }
        if (p.count_size > left) throw beyond(e, r);
        std::uint64_t length = 0;
        for (std::size_t b = 0; b < p.count_size; ++b) {
          const std::size_t i = big_endian ? b : p.count_size - 1 - b;
          length = length << 8 | static_cast<unsigned char>(bytes[at + i]);
        }
        if (p.count_signed && (length >> (8 * p.count_size - 1)) != 0) {
          throw InputError(name, "element " + e.name + " record " + std::to_string(r),
                           "binary PLY list of negative length");
        }
        at += p.count_size;
        if (length > (left - p.count_size) / p.size) {
          throw InputError(name, "element " + e.name + " record " + std::to_string(r),
                           "binary PLY list of " + std::to_string(length) +
                               " items, more than the data has left");
        }
        at += static_cast<std::size_t>(length * p.size);
      }
    }
  }
  if (line_end_first) {
    throw InputError(name, "data",
                     "binary PLY data that begins with a line-end byte (assimp 5.2 misreads it)");
  }
}

/// `bytes` as assimp is to read them: the PLY inputs assimp 5.2 misreads refused (the refuse_ply_*
/// checks above, each a no-op for bytes that are not PLY), binary PLY data padded
/// (pad_binary_ply), and the counts checked against the data assimp will see.
std::string ply_bytes_for_assimp(std::string_view bytes, const std::string& name) {
  refuse_ply_after_line_end(bytes, name);
  refuse_ply_without_end_header(bytes, name);
  refuse_ply_repeated_elements(bytes, name);
  std::string padded = pad_binary_ply(std::string(bytes), name);
  refuse_ply_counts_beyond_data(padded, name);
  return padded;
}

/// The file's bytes if it begins like a PLY file (assimp reads such a file whole anyway),
/// else its first bytes only; what refuse_ply_without_end_header needs. Also whole when it
/// begins with a line end, for refuse_ply_after_line_end.
std::string head_or_whole_ply(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string bytes(3, '\0');
  in.read(bytes.data(), 3);
  bytes.resize(static_cast<std::size_t>(in.gcount()));
  const char c = bytes.empty() ? 'x' : bytes[0];
  if (bytes.size() == 3 && (std::tolower(static_cast<unsigned char>(c)) == 'p' || c == '\n' ||
                            c == '\r' || c == '\0' || c == '\f')) {
    bytes.append(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return bytes;
}

/// Flattens the meshes of an assimp scene into one TriangleMesh: vertices posed by their
/// node's transform, scaled, converted to float, bit-identical positions merged.
class MeshBuilder {
 public:
  MeshBuilder(std::string name, double scale) : name_(std::move(name)), scale_(scale) {}

  /// Adds every vertex of `mesh` (in array order) and its faces: a polygon (i0, i1, ..., ik)
  /// as the fan (i0, ij, ij+1), points and lines dropped. `X` is the node's pose in the file's
  /// root frame.
  void add(const aiMesh& mesh, const Eigen::Matrix4d& X) {
    const bool identity = X == Eigen::Matrix4d::Identity();  // exact: keeps -0 and every bit
    std::vector<std::int32_t> index(mesh.mNumVertices);
    for (unsigned i = 0; i < mesh.mNumVertices; ++i) {
      const aiVector3D& v = mesh.mVertices[i];
      Eigen::Vector3d p(v.x, v.y, v.z);
      if (!identity) p = X.topLeftCorner<3, 3>() * p + X.topRightCorner<3, 1>();
      const Eigen::Vector3f q = (p * scale_).cast<float>();
      if (!q.allFinite()) {
        throw InputError(name_, "vertex " + std::to_string(xyz_.size() / 3),
                         "coordinate not finite after the node transforms and scaling by " +
                             std::to_string(scale_));
      }
      index[i] = weld(q);
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      // assimp's PLY reader leaves the faces a truncated file does not reach empty.
      if (face.mNumIndices == 0) throw InputError(name_, "", "a face without vertices: truncated or corrupt");
      for (unsigned c = 0; c < face.mNumIndices; ++c) {
        if (face.mIndices[c] >= mesh.mNumVertices) {  // ValidateDataStructure checked it too
          throw InputError(name_, "", "face index out of range");
        }
      }
      for (unsigned j = 1; j + 1 < face.mNumIndices; ++j) {
        triangles_.insert(triangles_.end(), {index[face.mIndices[0]], index[face.mIndices[j]],
                                             index[face.mIndices[j + 1]]});
      }
    }
  }

  TriangleMesh finish() const {
    if (triangles_.empty()) throw InputError(name_, "", "mesh has no triangles");
    TriangleMesh mesh;
    mesh.vertices.resize(3, static_cast<Eigen::Index>(xyz_.size() / 3));
    std::copy(xyz_.begin(), xyz_.end(), mesh.vertices.data());
    mesh.triangles.resize(3, static_cast<Eigen::Index>(triangles_.size() / 3));
    std::copy(triangles_.begin(), triangles_.end(), mesh.triangles.data());
    return mesh;
  }

 private:
  using Key = std::array<std::uint32_t, 3>;
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = 0x9E3779B97F4A7C15ull;
      for (std::uint32_t b : k) h ^= b + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
      return static_cast<std::size_t>(h);
    }
  };

  std::int32_t weld(const Eigen::Vector3f& q) {
    // + 0.0f makes -0 and +0 one key; the first vertex's own bits are kept.
    const Key key{std::bit_cast<std::uint32_t>(q.x() + 0.0f), std::bit_cast<std::uint32_t>(q.y() + 0.0f),
                  std::bit_cast<std::uint32_t>(q.z() + 0.0f)};
    if (xyz_.size() / 3 >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
      throw InputError(name_, "", "too many vertices");
    }
    const auto [it, inserted] = index_.try_emplace(key, static_cast<std::int32_t>(xyz_.size() / 3));
    if (inserted) xyz_.insert(xyz_.end(), {q.x(), q.y(), q.z()});
    return it->second;
  }

  std::string name_;
  double scale_;
  std::vector<float> xyz_;
  std::vector<std::int32_t> triangles_;
  std::unordered_map<Key, std::int32_t, KeyHash> index_;
};

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d out;
  for (unsigned r = 0; r < 4; ++r) {
    for (unsigned c = 0; c < 4; ++c) out(r, c) = m[r][c];
  }
  return out;
}

/// Every mesh of `scene` as seen from its root: the node tree walked depth first, children in
/// order, with an explicit stack (a hostile file may nest deeply).
TriangleMesh flatten(const aiScene& scene, const std::string& name, double scale) {
  if (scene.mFlags & AI_SCENE_FLAGS_INCOMPLETE) throw InputError(name, "", "assimp: the file is incomplete");
  if (!scene.mRootNode) throw InputError(name, "", "assimp: the file has no node tree");
  MeshBuilder builder(name, scale);
  std::vector<std::pair<const aiNode*, Eigen::Matrix4d>> stack;
  stack.emplace_back(scene.mRootNode, to_eigen(scene.mRootNode->mTransformation));
  while (!stack.empty()) {
    const auto [node, X] = stack.back();
    stack.pop_back();
    for (unsigned i = 0; i < node->mNumMeshes; ++i) {
      if (node->mMeshes[i] >= scene.mNumMeshes) throw InputError(name, "", "node names a mesh out of range");
      builder.add(*scene.mMeshes[node->mMeshes[i]], X);
    }
    for (unsigned c = node->mNumChildren; c-- > 0;) {
      const aiNode* child = node->mChildren[c];
      stack.emplace_back(child, X * to_eigen(child->mTransformation));
    }
  }
  return builder.finish();
}

/// Runs `read` (an Importer call) and turns whatever assimp throws into an InputError: every
/// failure of a reader is a property of the file.
template <typename Read>
const aiScene* read_with(Assimp::Importer* importer, const std::string& name, Read read) {
  const aiScene* scene = nullptr;
  try {
    scene = read(importer);
  } catch (const std::exception& e) {
    throw InputError(name, "", std::string("assimp: ") + e.what());
  }
  if (!scene) throw InputError(name, "", assimp_error(*importer));
  return scene;
}

/// The layout write_ply_points writes, recognised from the header: binary little-endian, one
/// element "vertex" with float x y z, then optionally float nx ny nz, then optionally ushort
/// scan_count, comments allowed after the format line.
struct OwnCloudLayout {
  std::size_t count = 0;  ///< vertices declared
  std::size_t body = 0;   ///< offset of the first byte after "end_header\n"
  bool normals = false;
  bool counts = false;
  std::size_t stride() const { return 12 + (normals ? 12 : 0) + (counts ? 2 : 0); }
};

std::optional<OwnCloudLayout> own_cloud_layout(std::string_view bytes) {
  const std::size_t end = bytes.find("\nend_header\n");
  if (bytes.rfind("ply\n", 0) != 0 || end == std::string_view::npos) return std::nullopt;
  std::vector<std::string_view> lines;
  for (std::size_t at = 4; at <= end;) {
    const std::size_t stop = bytes.find('\n', at);
    lines.push_back(bytes.substr(at, stop - at));
    at = stop + 1;
  }
  std::size_t i = 0;
  const auto take = [&](std::string_view line) {
    if (i < lines.size() && lines[i] == line) { ++i; return true; }
    return false;
  };
  if (!take("format binary_little_endian 1.0")) return std::nullopt;
  while (i < lines.size() && lines[i].rfind("comment ", 0) == 0) ++i;
  constexpr std::string_view kElement = "element vertex ";
  if (i == lines.size() || lines[i].rfind(kElement, 0) != 0) return std::nullopt;
  OwnCloudLayout layout;
  const std::string_view count = lines[i++].substr(kElement.size());
  const auto [ptr, ec] = std::from_chars(count.data(), count.data() + count.size(), layout.count);
  if (ec != std::errc() || ptr != count.data() + count.size()) return std::nullopt;
  if (!take("property float x") || !take("property float y") || !take("property float z")) return std::nullopt;
  layout.normals = take("property float nx");
  if (layout.normals && (!take("property float ny") || !take("property float nz"))) return std::nullopt;
  layout.counts = take("property ushort scan_count");
  if (i != lines.size()) return std::nullopt;
  layout.body = end + 12;
  return layout;
}

template <typename T>
T get_le(const char* p) {
  std::array<char, sizeof(T)> b;
  std::memcpy(b.data(), p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(b.begin(), b.end());
  return std::bit_cast<T>(b);
}

PointSet read_own_cloud(std::string_view bytes, const OwnCloudLayout& layout, const std::string& name) {
  const std::size_t held = bytes.size() - layout.body, stride = layout.stride();
  if (layout.count > held / stride || held != layout.count * stride) {
    throw InputError(name, "element vertex",
                     "the header declares " + std::to_string(layout.count) + " vertices of " +
                         std::to_string(stride) + " bytes, but " + std::to_string(held) +
                         " bytes follow it: truncated or corrupt");
  }
  PointSet points(layout.count, layout.normals, layout.counts);
  const char* p = bytes.data() + layout.body;
  for (std::size_t i = 0; i < layout.count; ++i) {
    const auto c = static_cast<Eigen::Index>(i);
    for (int k = 0; k < 3; ++k, p += 4) points.mutable_xyz()(k, c) = get_le<float>(p);
    if (!points.xyz().col(c).allFinite()) throw InputError(name, "vertex " + std::to_string(i), "non-finite coordinate");
    if (layout.normals) {
      for (int k = 0; k < 3; ++k, p += 4) points.mutable_normals()(k, c) = get_le<float>(p);
    }
    if (layout.counts) { points.mutable_scan_count()[i] = get_le<std::uint16_t>(p); p += 2; }
  }
  return points;
}

/// The vertices of every mesh of `scene`, in mesh order, with normals if every mesh has them.
PointSet points_of(const aiScene& scene, const std::string& name) {
  std::size_t n = 0;
  bool normals = scene.mNumMeshes > 0;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    n += scene.mMeshes[m]->mNumVertices;
    normals = normals && scene.mMeshes[m]->HasNormals();
  }
  PointSet points(n, normals);
  Eigen::Index j = 0;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh& mesh = *scene.mMeshes[m];
    for (unsigned i = 0; i < mesh.mNumVertices; ++i, ++j) {
      const aiVector3D& p = mesh.mVertices[i];
      points.mutable_xyz().col(j) << p.x, p.y, p.z;
      if (!points.xyz().col(j).allFinite()) {
        throw InputError(name, "vertex " + std::to_string(j), "non-finite coordinate");
      }
      if (normals) points.mutable_normals().col(j) << mesh.mNormals[i].x, mesh.mNormals[i].y, mesh.mNormals[i].z;
    }
  }
  return points;
}

/// A point cloud from its bytes: write_ply_points's own layout directly, anything else through
/// `read` (an assimp call without post-processing: ValidateDataStructure refuses a mesh
/// without faces, which a point cloud is).
template <typename Read>
PointSet points_from_bytes(std::string_view bytes, const std::string& name, Read read) {
  if (const std::optional<OwnCloudLayout> layout = own_cloud_layout(bytes)) return read_own_cloud(bytes, *layout, name);
  const std::string padded = ply_bytes_for_assimp(bytes, name);
  MeshImporter importer;
  return points_of(*read_with(importer.get(), name, [&](Assimp::Importer* i) { return read(i, padded); }),
                   name);
}

template <typename T>
void put_le(std::string* out, T value) {
  std::array<char, sizeof(T)> b;
  std::memcpy(b.data(), &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(b.begin(), b.end());
  out->append(b.data(), b.size());
}


}  // namespace

bool is_mesh_format_supported(const std::filesystem::path& file) {
  std::string extension = file.extension().string();
  if (extension.size() < 2) return false;
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return std::find(kFormats.begin(), kFormats.end(), std::string_view(extension).substr(1)) != kFormats.end();
}

TriangleMesh load_mesh(const std::filesystem::path& file, double scale) {
  check_is_file(file);
  if (!is_mesh_format_supported(file)) {
    throw InputError(file.string(), "", "unknown mesh format '" + file.extension().string() +
                                            "' (expected .ply, .obj, .stl, .off, .gltf, .glb or .dae)");
  }
  const std::string head = head_or_whole_ply(file);
  // Padding applies to "ply" only: "PLY" (assimp reads it from the file, unpadded) and the
  // other formats' heads come back as they are.
  const std::string bytes = ply_bytes_for_assimp(head, file.string());
  MeshImporter importer;
  if (head.rfind("ply", 0) == 0) {  // the whole file: read from memory, padded if need be
    const aiScene* scene = read_with(importer.get(), file.string(), [&](Assimp::Importer* i) {
      return i->ReadFileFromMemory(bytes.data(), bytes.size(), kMeshSteps, "ply");
    });
    return flatten(*scene, file.string(), scale);
  }
  const aiScene* scene = read_with(importer.get(), file.string(), [&](Assimp::Importer* i) {
    return i->ReadFile(file.string(), kMeshSteps);
  });
  return flatten(*scene, file.string(), scale);
}

TriangleMesh load_mesh_from_memory(std::string_view bytes, const std::string& format,
                                   const std::string& name, double scale) {
  const std::string padded = ply_bytes_for_assimp(bytes, name);
  MeshImporter importer;
  const aiScene* scene = read_with(importer.get(), name, [&](Assimp::Importer* i) {
    return i->ReadFileFromMemory(padded.data(), padded.size(), kMeshSteps, format.c_str());
  });
  return flatten(*scene, name, scale);
}

PointSet load_ply_points(const std::filesystem::path& file) {
  check_is_file(file);
  std::ifstream in(file, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(file.string(), "", "read error");
  // A PLY file from its (padded) bytes; another format by its name, as assimp reads it.
  return points_from_bytes(bytes, file.string(), [&](Assimp::Importer* i, const std::string& b) {
    return b.rfind("ply", 0) == 0 ? i->ReadFileFromMemory(b.data(), b.size(), 0, "ply")
                                  : i->ReadFile(file.string(), 0);
  });
}

PointSet load_ply_points_from_memory(std::string_view bytes, const std::string& name) {
  return points_from_bytes(bytes, name, [](Assimp::Importer* i, const std::string& b) {
    return i->ReadFileFromMemory(b.data(), b.size(), 0, "ply");
  });
}

namespace {

void write_ply_mesh_with(const std::filesystem::path& file, const TriangleMesh& mesh,
                         const Eigen::Matrix3Xf* normals) {
  const int nv = mesh.num_vertices(), nt = mesh.num_triangles();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by insitu\n";
  out.append("element vertex ").append(std::to_string(nv));
  out += "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  out.append("element face ").append(std::to_string(nt));
  out += "\nproperty list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + (normals ? 24 : 12) * static_cast<std::size_t>(nv) +
              13 * static_cast<std::size_t>(nt));
  for (int i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) put_le<float>(&out, mesh.vertices(k, i));
    if (normals) {
      for (int k = 0; k < 3; ++k) put_le<float>(&out, (*normals)(k, i));
    }
  }
  for (int t = 0; t < nt; ++t) {
    put_le<std::uint8_t>(&out, 3);
    for (int k = 0; k < 3; ++k) put_le<std::int32_t>(&out, mesh.triangles(k, t));
  }
  write_file_atomically(file, out);
}

}  // namespace

void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh) {
  write_ply_mesh_with(file, mesh, nullptr);
}

void write_ply_mesh(const std::filesystem::path& file, const TriangleMesh& mesh,
                    const Eigen::Matrix3Xf& normals) {
  if (normals.cols() != mesh.vertices.cols())
    throw std::invalid_argument("write_ply_mesh: one normal a vertex");
  write_ply_mesh_with(file, mesh, &normals);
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
