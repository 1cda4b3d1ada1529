// Mesh readers: one test per error code on the npm stl-models corpus and on files broken one way
// each; coordinates read exactly as double; cross-check against OpenMesh's readers.
#include <gtest/gtest.h>

#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "gbuf/file_io.h"
#include "gbuf/mesh_io.h"

#ifdef GBCAM_HAVE_OPENMESH
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#endif

using gbuf::ErrorCode;
using gbuf::MeshFormat;
using gbuf::ParseMesh;

namespace {

const std::string kData = GBCAM_TEST_DATA "/stl-models/";

std::string Temp(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "gbcam-mesh-io-test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void Write(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

bool HasWarning(const gbuf::MeshFile& f, const std::string& needle) {
  for (const auto& w : f.warnings)
    if (w.find(needle) != std::string::npos) return true;
  return false;
}

double TotalArea(const gbuf::Mesh& m) {
  double a = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t)
    a += 0.5 * (m.v(static_cast<int>(t), 1) - m.v(static_cast<int>(t), 0))
                   .cross(m.v(static_cast<int>(t), 2) - m.v(static_cast<int>(t), 0))
                   .norm();
  return a;
}

}  // namespace

struct BrokenCase {
  const char* file;
  ErrorCode code;        // kOk: loads
  const char* message;   // substring of the error or of a warning
};

class StlCorpus : public ::testing::TestWithParam<BrokenCase> {};

TEST_P(StlCorpus, GivesTheExpectedVerdict) {
  const BrokenCase c = GetParam();
  auto r = gbuf::ReadMesh(kData + c.file);
  if (c.code == ErrorCode::kOk) {
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_TRUE(std::string(c.message).empty() || HasWarning(*r, c.message)) << c.file;
  } else {
    ASSERT_FALSE(r.ok()) << c.file << " loaded with " << r->mesh.triangles.size() << " triangles";
    EXPECT_EQ(r.status().code(), c.code) << r.status().ToString();
    EXPECT_NE(r.status().ToString().find(c.message), std::string::npos) << r.status().ToString();
    EXPECT_NE(r.status().ToString().find(c.file), std::string::npos) << "error names the file";
  }
}

std::string CaseName(const ::testing::TestParamInfo<BrokenCase>& info) {
  std::string n = info.param.file;
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(
    NpmStlModels, StlCorpus,
    ::testing::Values(
        BrokenCase{"broken/empty.stl", ErrorCode::kEmptyFile, "empty"},
        BrokenCase{"broken/incorrectFaceCounter.bin.stl", ErrorCode::kTruncated, "284 bytes"},
        BrokenCase{"broken/fourVertices.ascii.stl", ErrorCode::kBadFace, ":7:"},
        BrokenCase{"broken/quad.ascii.stl", ErrorCode::kBadFace, "more than 3 vertices"},
        BrokenCase{"broken/twoVertices.ascii.stl", ErrorCode::kBadFace, "has 2 vertices"},
        // "facet normal" with no numbers: the geometry is intact, other readers take it.
        BrokenCase{"broken/missingNormal.ascii.stl", ErrorCode::kOk, "'facet normal' with no numbers"},
        BrokenCase{"broken/missingEndsolid.ascii.stl", ErrorCode::kSyntax, "endsolid"},
        BrokenCase{"misc/faceless.ascii.stl", ErrorCode::kNoTriangles, "no triangle"},
        BrokenCase{"broken/notANumberNormal.ascii.stl", ErrorCode::kOk, "NaN"},
        BrokenCase{"broken/wrongNormal.ascii.stl", ErrorCode::kOk, "disagree"},
        BrokenCase{"broken/wrongNormals.ascii.stl", ErrorCode::kOk, "disagree"},
        BrokenCase{"broken/solidNameMismatch.ascii.stl", ErrorCode::kOk, "does not match"},
        BrokenCase{"broken/wrongHeader.bin.stl", ErrorCode::kOk, "begins with 'solid'"},
        // Not what its name says: bytes >= 0x80 were replaced by U+FFFD (saved as text).
        BrokenCase{"misc/multiWordName.bin.stl", ErrorCode::kTruncated, "saved as text"},
        BrokenCase{"broken/missingFace.ascii.stl", ErrorCode::kOk, ""},
        BrokenCase{"broken/singleFace.ascii.stl", ErrorCode::kOk, ""}),
    CaseName);

TEST(StlReader, BinaryWithSolidHeaderIsReadAsBinary) {
  // wrongHeader.bin.stl: a binary cube whose 80-byte header begins with "solid".
  auto r = gbuf::ReadMesh(kData + "broken/wrongHeader.bin.stl");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->format, "stl-binary");
  const auto s = gbuf::AnalyzeMesh(r->mesh);
  EXPECT_EQ(s.triangles, 12);
  EXPECT_EQ(s.vertices, 8);
  EXPECT_TRUE(s.closed());
}

TEST(StlReader, AsciiAndBinaryTetrahedraAgreeAndMinusZeroWelds) {
  auto a = gbuf::ReadMesh(kData + "polytopes/tetrahedron.ascii.stl");
  auto b = gbuf::ReadMesh(kData + "polytopes/tetrahedron.bin.stl");
  auto z = gbuf::ReadMesh(kData + "polytopes/tetrahedronMinusZero.bin.stl");
  ASSERT_TRUE(a.ok() && b.ok() && z.ok());
  EXPECT_EQ(a->format, "stl-ascii");
  EXPECT_EQ(b->format, "stl-binary");
  for (auto* m : {&*a, &*b, &*z}) {
    const auto s = gbuf::AnalyzeMesh(m->mesh);
    EXPECT_EQ(s.triangles, 4);
    EXPECT_EQ(s.vertices, 4) << "-0 and 0 are one vertex";
    EXPECT_EQ(s.boundaryEdges, 0);
    EXPECT_EQ(s.inconsistentEdges, 0);
  }
  EXPECT_DOUBLE_EQ(TotalArea(a->mesh), TotalArea(b->mesh));
}

TEST(StlReader, OpenMeshesAreReported) {
  auto m = gbuf::ReadMesh(kData + "broken/missingFace.ascii.stl");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(gbuf::AnalyzeMesh(m->mesh).boundaryEdges, 3);  // the missing face's three edges
  auto s = gbuf::ReadMesh(kData + "broken/singleFace.ascii.stl");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(gbuf::AnalyzeMesh(s->mesh).boundaryEdges, 3);
}

TEST(StlReader, TruncatedBinaryNamesTheSizes) {
  auto bytes = gbuf::ReadFileBytes(kData + "polytopes/cube.bin.stl");
  ASSERT_TRUE(bytes.ok());
  const std::string cut = bytes->substr(0, bytes->size() - 10);
  auto r = ParseMesh(cut, "cut.stl", MeshFormat::kStl);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kTruncated);
  EXPECT_NE(r.status().message().find("12 triangles"), std::string::npos) << r.status().ToString();
  EXPECT_NE(r.status().message().find(std::to_string(cut.size())), std::string::npos);
  auto tiny = ParseMesh("abc", "tiny.stl", MeshFormat::kStl);
  EXPECT_EQ(tiny.status().code(), ErrorCode::kTruncated);
}

TEST(StlReader, NonFiniteCoordinatesAreErrorsWithTheirPlace) {
  const std::string ascii =
      "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 nan\n"
      "   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n";
  auto r = ParseMesh(ascii, "nan.stl", MeshFormat::kStl);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kNonFinite);
  EXPECT_EQ(r.status().loc().line, 5);

  auto bytes = gbuf::ReadFileBytes(kData + "polytopes/cube.bin.stl");
  ASSERT_TRUE(bytes.ok());
  std::string bin = *bytes;
  const float inf = INFINITY;
  std::memcpy(bin.data() + 84 + 50 * 3 + 12 + 4, &inf, 4);  // triangle 3, vertex 1, y
  auto b = ParseMesh(bin, "inf.stl", MeshFormat::kStl);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), ErrorCode::kNonFinite);
  EXPECT_NE(b.status().message().find("triangle 3"), std::string::npos) << b.status().ToString();
}

TEST(StlReader, SolidHeaderThatIsNeitherAsciiNorBinaryIsAmbiguous) {
  std::string junk = "solid x\n";
  junk.append(100, '\0');
  auto r = ParseMesh(junk, "junk.stl", MeshFormat::kStl);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kAmbiguousHeader);
}

TEST(MissingFile, IsAFileOpenError) {
  auto r = gbuf::ReadMesh("/nonexistent/part.stl");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kFileOpen);
  EXPECT_NE(r.status().ToString().find("/nonexistent/part.stl"), std::string::npos);
}

TEST(ObjReader, KeepsDoublePrecisionAndHandlesTheCommonForms) {
  const std::string obj =
      "# far from the origin\nmtllib x.mtl\no part\n"
      "v 100000.123456789 100000.987654321 3.3\nv 100001 100000 0 1.0\nv 100000 100001 0 0.2 0.3 0.4\n"
      "v 100001 100001 0\nvt 0 0\nvn 0 0 1\n"
      "f 1/1/1 2/1/1 4/1/1\nf -4//1 -1//1 -2//1\nf 1 2 4 3\n";
  auto r = ParseMesh(obj, "p.obj", MeshFormat::kObj);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->mesh.vertices[0].x(), 100000.123456789);  // exactly the parsed double
  EXPECT_EQ(r->mesh.vertices[0].y(), 100000.987654321);
  EXPECT_EQ(r->mesh.vertices[0].z(), 3.3);
  EXPECT_EQ(r->mesh.triangles.size(), 4u);  // 1 + 1 + a quad split in two
  EXPECT_EQ(r->polygonsSplit, 1);
  EXPECT_EQ(r->mesh.triangles[1][0], 0);    // -4 of 4 vertices is the first
  EXPECT_EQ(r->mesh.triangles[1][1], 3);
}

TEST(ObjReader, ErrorsNameLineAndColumn) {
  auto bad = ParseMesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "bad.obj", MeshFormat::kObj);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), ErrorCode::kBadIndex);
  EXPECT_EQ(bad.status().loc().line, 4);
  EXPECT_EQ(bad.status().loc().column, 7);
  auto two = ParseMesh("v 0 0 0\nv 1 0 0\nf 1 2\n", "two.obj", MeshFormat::kObj);
  EXPECT_EQ(two.status().code(), ErrorCode::kBadFace);
  auto word = ParseMesh("v 0 zero 0\n", "w.obj", MeshFormat::kObj);
  EXPECT_EQ(word.status().code(), ErrorCode::kSyntax);
  EXPECT_EQ(word.status().loc().column, 5);
  auto inf = ParseMesh("v 0 inf 0\n", "i.obj", MeshFormat::kObj);
  EXPECT_EQ(inf.status().code(), ErrorCode::kNonFinite);
  auto none = ParseMesh("v 0 0 0\n", "n.obj", MeshFormat::kObj);
  EXPECT_EQ(none.status().code(), ErrorCode::kNoTriangles);
}

TEST(OffReader, ReadsCountsCommentsAndColours) {
  const std::string off =
      "OFF # a square\n4 2 0\n0 0 0\n1 0 0 255 0 0\n1 1 0\n0 1 0\n# faces\n3 0 1 2 1 0 0\n3 0 2 3\n";
  auto r = ParseMesh(off, "sq.off", MeshFormat::kOff);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->mesh.triangles.size(), 2u);
  EXPECT_EQ(gbuf::AnalyzeMesh(r->mesh).boundaryEdges, 4);
  auto cut = ParseMesh("OFF\n4 2 0\n0 0 0\n1 0 0\n", "cut.off", MeshFormat::kOff);
  EXPECT_EQ(cut.status().code(), ErrorCode::kTruncated);
  auto idx = ParseMesh("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "i.off", MeshFormat::kOff);
  EXPECT_EQ(idx.status().code(), ErrorCode::kBadIndex);
  EXPECT_EQ(idx.status().loc().line, 6);
  auto bin = ParseMesh("OFF BINARY\n", "b.off", MeshFormat::kOff);
  EXPECT_EQ(bin.status().code(), ErrorCode::kUnsupported);
}

namespace {

std::string PlyHeader(const std::string& format) {
  return "ply\nformat " + format + " 1.0\ncomment test\nelement vertex 3\nproperty double x\n"
         "property double y\nproperty double z\nproperty uchar red\nelement face 1\n"
         "property list uchar int vertex_indices\nelement edge 1\nproperty int vertex1\n"
         "property int vertex2\nend_header\n";
}

template <class T>
void Put(std::string& s, T v, bool bigEndian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (bigEndian != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}

std::string PlyBinary(bool bigEndian) {
  std::string s = PlyHeader(bigEndian ? "binary_big_endian" : "binary_little_endian");
  const double v[3][3] = {{100000.123456789, 7.25, -1}, {100001, 7.25, -1}, {100000, 8.25, 2}};
  for (const auto& p : v) {
    for (double c : p) Put(s, c, bigEndian);
    Put<uint8_t>(s, 200, bigEndian);
  }
  Put<uint8_t>(s, 3, bigEndian);
  for (int i : {0, 1, 2}) Put<int32_t>(s, i, bigEndian);
  Put<int32_t>(s, 0, bigEndian);
  Put<int32_t>(s, 1, bigEndian);
  return s;
}

}  // namespace

TEST(PlyReader, AsciiAndBothBinaryOrdersAgreeExactly) {
  const std::string ascii = PlyHeader("ascii") +
                            "100000.123456789 7.25 -1 200\n100001 7.25 -1 200\n100000 8.25 2 200\n"
                            "3 0 1 2\n0 1\n";
  auto a = ParseMesh(ascii, "a.ply", MeshFormat::kPly);
  auto le = ParseMesh(PlyBinary(false), "le.ply", MeshFormat::kPly);
  auto be = ParseMesh(PlyBinary(true), "be.ply", MeshFormat::kPly);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(le.ok()) << le.status().ToString();
  ASSERT_TRUE(be.ok()) << be.status().ToString();
  EXPECT_EQ(a->format, "ply-ascii");
  EXPECT_EQ(le->format, "ply-binary-le");
  EXPECT_EQ(be->format, "ply-binary-be");
  for (auto* m : {&*a, &*le, &*be}) {
    ASSERT_EQ(m->mesh.triangles.size(), 1u);
    EXPECT_EQ(m->mesh.vertices[0].x(), 100000.123456789);
    EXPECT_EQ(m->mesh.vertices[2].z(), 2.0);
  }
  const std::string cut = PlyBinary(false).substr(0, PlyBinary(false).size() - 6);
  auto t = ParseMesh(cut, "cut.ply", MeshFormat::kPly);
  EXPECT_EQ(t.status().code(), ErrorCode::kTruncated);
  auto noz = ParseMesh("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
                       "noz.ply", MeshFormat::kPly);
  EXPECT_EQ(noz.status().code(), ErrorCode::kSyntax);
}

TEST(MeshFormatSniffing, UnknownExtensionsAreReadByContent) {
  const std::string off = Temp("square.mesh");
  Write(off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  auto r = gbuf::ReadMesh(off);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->format, "off");
  // An OBJ longer than 84 bytes is not mistaken for a binary STL.
  const std::string obj = Temp("sq.mesh");
  Write(obj, "# a unit square, two triangles, written by hand\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n");
  auto o = gbuf::ReadMesh(obj);
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->format, "obj");
  EXPECT_EQ(o->mesh.triangles.size(), 2u);
}

// A facet whose normal has no numbers reads as the same triangle as with its normal given, with
// one warning that counts such facets; a normal cut short (one or two numbers) is still an error.
TEST(StlReader, MissingFacetNormalNumbersAreReadWithAWarning) {
  auto facet = [](const char* normal) {
    return std::string("facet normal") + normal + "\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0.5\nendloop\nendfacet\n";
  };
  const std::string with = "solid s\n" + facet(" 0 -0.447 0.894") + facet(" 0 -0.447 0.894") + "endsolid s\n";
  const std::string without = "solid s\n" + facet("") + facet(" 0 -0.447 0.894") + "endsolid s\n";
  auto a = ParseMesh(with, "with.stl", MeshFormat::kStl), b = ParseMesh(without, "without.stl", MeshFormat::kStl);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(a->mesh.vertices, b->mesh.vertices);
  EXPECT_EQ(a->mesh.triangles, b->mesh.triangles);
  EXPECT_TRUE(a->warnings.empty());
  ASSERT_EQ(b->warnings.size(), 1u);
  EXPECT_NE(b->warnings[0].find("1 facets have 'facet normal' with no numbers"), std::string::npos) << b->warnings[0];
  auto cut = ParseMesh("solid s\n" + facet(" 0 1") + "endsolid s\n", "cut.stl", MeshFormat::kStl);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), ErrorCode::kSyntax);
  EXPECT_EQ(cut.status().loc().line, 3) << cut.status().ToString();
}

TEST(StlReader, AsciiWithByteOrderMarkOrLeadingBlanks) {
  const std::string body = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                           "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n";
  for (const std::string& prefix : {std::string("\xEF\xBB\xBF"), std::string("  \n")}) {
    auto r = ParseMesh(prefix + body, "bom.stl", MeshFormat::kStl);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->format, "stl-ascii");
  }
}

TEST(MeshReaders, RejectWhatWouldBeMisread) {
  // PLY indices stored as floats must be whole numbers.
  auto ply = ParseMesh("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                       "property float z\nelement face 1\nproperty list uchar float vertex_indices\nend_header\n"
                       "0 0 0\n1 0 0\n0 1 0\n3 0.4 1.9 2.7\n", "f.ply", MeshFormat::kPly);
  EXPECT_EQ(ply.status().code(), ErrorCode::kSyntax) << ply.status().ToString();
  // An OFF vertex line with two numbers does not borrow the next line's.
  auto off = ParseMesh("OFF\n3 1 0\n0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "short.off", MeshFormat::kOff);
  EXPECT_EQ(off.status().code(), ErrorCode::kSyntax) << off.status().ToString();
  EXPECT_EQ(off.status().loc().line, 3);
  // Coordinates beyond ±1e12 mm would overflow the exact predicates.
  auto far = ParseMesh("v 0 0 0\nv 1e13 0 0\nv 0 1 0\nf 1 2 3\n", "far.obj", MeshFormat::kObj);
  EXPECT_EQ(far.status().code(), ErrorCode::kOutOfRange);
  // A folder is not a mesh.
  auto dir = gbuf::ReadMesh(std::filesystem::temp_directory_path().string());
  EXPECT_EQ(dir.status().code(), ErrorCode::kFileOpen);
}

#ifdef GBCAM_HAVE_OPENMESH
// OpenMesh (an independent reader, float precision) sees the same triangles in good files.
TEST(MeshReadersVsOpenMesh, SameTrianglesAndAreaOnGoodFiles) {
  std::vector<std::string> files = {kData + "polytopes/cube.ascii.stl", kData + "polytopes/cube.bin.stl",
                                    kData + "polytopes/unitCube.ascii.stl",
                                    kData + "polytopes/tetrahedron.bin.stl"};
  const std::string obj = Temp("quad.obj"), off = Temp("quad.off"), ply = Temp("tri.ply");
  Write(obj, "v 0 0 0\nv 2 0 0.5\nv 2 3 1\nv 0 3 0.25\nf 1 2 3 4\n");
  Write(off, "OFF\n4 2 0\n0 0 0\n2 0 0.5\n2 3 1\n0 3 0.25\n3 0 1 2\n3 0 2 3\n");
  // Small coordinates: OpenMesh reads floats, which would blur 1e5-sized ones.
  Write(ply, "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n");
  {
    std::string body;
    for (float c : {0.f, 0.f, 0.f, 1.5f, 0.f, 0.25f, 0.f, 2.f, 1.f}) Put(body, c, false);
    Put<uint8_t>(body, 3, false);
    for (int i : {0, 1, 2}) Put<int32_t>(body, i, false);
    std::ofstream(ply, std::ios::binary | std::ios::app) << body;
  }
  files.insert(files.end(), {obj, off, ply});
  for (const auto& f : files) {
    auto ours = gbuf::ReadMesh(f);
    ASSERT_TRUE(ours.ok()) << ours.status().ToString();
    OpenMesh::PolyMesh_ArrayKernelT<> om;
    ASSERT_TRUE(OpenMesh::IO::read_mesh(om, f)) << f;
    double omArea = 0;
    size_t omTris = 0;
    for (auto fh : om.faces()) {
      std::vector<OpenMesh::Vec3f> p;
      for (auto vh : om.fv_range(fh)) p.push_back(om.point(vh));
      for (size_t k = 1; k + 1 < p.size(); ++k) {
        omArea += 0.5 * OpenMesh::cross(p[k] - p[0], p[k + 1] - p[0]).norm();
        ++omTris;
      }
    }
    EXPECT_EQ(ours->mesh.triangles.size(), omTris) << f;
    // OpenMesh holds float coordinates: relative agreement to a few float ulps.
    EXPECT_NEAR(TotalArea(ours->mesh), omArea, 1e-6 * omArea) << f;
  }
}
#endif
