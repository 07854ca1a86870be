// OpenEXR writer/reader on top of Imf::OutputFile / Imf::InputFile with an
// explicit FrameBuffer, so channel names are free-form. The writer streams
// into an AtomicFile through a small Imf::OStream adapter: OpenEXR's own
// file stream would swallow errors raised while ~OutputFile writes the line
// offset table, whereas stdio errors stay visible to AtomicFile::commit().
#include "film/exr_writer.h"

#include "film/atomic_file.h"

#include <ImfChannelList.h>
#include <ImfDoubleAttribute.h>
#include <ImfFloatVectorAttribute.h>
#include <ImfStringAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfPixelType.h>

#include <cerrno>
#include <cstring>
#include <set>
#include <stdexcept>

namespace tof {

namespace {

class StdioOStream : public Imf::OStream {
 public:
  StdioOStream(std::FILE* f, const std::string& name) : Imf::OStream(name.c_str()), f_(f) {}
  void write(const char c[], int n) override {
    if (n > 0 && std::fwrite(c, 1, static_cast<std::size_t>(n), f_) != static_cast<std::size_t>(n))
      throw std::runtime_error(std::string("write failed: ") + std::strerror(errno));
  }
  uint64_t tellp() override {
    const off_t p = ::ftello(f_);
    if (p < 0) throw std::runtime_error(std::string("ftello: ") + std::strerror(errno));
    return static_cast<uint64_t>(p);
  }
  void seekp(uint64_t pos) override {
    if (::fseeko(f_, static_cast<off_t>(pos), SEEK_SET) != 0)
      throw std::runtime_error(std::string("fseeko: ") + std::strerror(errno));
  }

 private:
  std::FILE* f_;
};

[[noreturn]] void write_fail(const std::string& path, const std::string& why) {
  throw std::runtime_error("cannot write " + path + ": " + why);
}

}  // namespace

void write_exr(const std::string& path, int width, int height,
               const std::vector<ExrChannel>& channels) {
  // Validate before touching the disk.
  if (width <= 0 || height <= 0)
    write_fail(path, "image size " + std::to_string(width) + "x" + std::to_string(height));
  if (channels.empty()) write_fail(path, "no channels");
  const std::size_t npix = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  std::set<std::string> names;
  for (const auto& c : channels) {
    if (c.name.empty()) write_fail(path, "empty channel name");
    if (!names.insert(c.name).second) write_fail(path, "duplicate channel \"" + c.name + "\"");
    if (c.data.size() != npix)
      write_fail(path, "channel \"" + c.name + "\" has " + std::to_string(c.data.size()) +
                           " values, expected " + std::to_string(npix));
  }

  AtomicFile out(path);  // throws "cannot write <path>: ..." itself
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer fb;
    const std::size_t xs = sizeof(float), ys = sizeof(float) * static_cast<std::size_t>(width);
    for (const auto& c : channels) {
      header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
      // OpenEXR's Slice takes a non-const pointer but only reads when writing.
      fb.insert(c.name, Imf::Slice(Imf::FLOAT,
                                   reinterpret_cast<char*>(const_cast<float*>(c.data.data())),
                                   xs, ys));
    }
    StdioOStream os(out.file(), out.temp_path());
    {
      Imf::OutputFile file(os, header);
      file.setFrameBuffer(fb);
      file.writePixels(height);
    }  // ~OutputFile writes the offset table; errors surface in commit()
  } catch (const std::exception& e) {
    write_fail(path, e.what());  // ~AtomicFile removes the temporary file
  }
  out.commit();
}

struct ExrStream::Impl {
  std::string path;
  AtomicFile out;
  std::unique_ptr<StdioOStream> os;
  std::unique_ptr<Imf::OutputFile> file;
  std::vector<std::string> channels;
  int width, height, row = 0;
  Impl(const std::string& p, int w, int h) : path(p), out(p), width(w), height(h) {}
};

ExrStream::ExrStream(const std::string& path, int width, int height, const std::vector<std::string>& channels,
                     const ExrAttributes& attrs) {
  if (width <= 0 || height <= 0)
    write_fail(path, "image size " + std::to_string(width) + "x" + std::to_string(height));
  if (channels.empty()) write_fail(path, "no channels");
  std::set<std::string> names;
  for (const auto& c : channels)
    if (c.empty() || !names.insert(c).second) write_fail(path, "empty or duplicate channel \"" + c + "\"");
  impl_ = std::make_unique<Impl>(path, width, height);
  impl_->channels = channels;
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    for (const auto& c : channels) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
    for (const auto& [k, v] : attrs.text) header.insert(k, Imf::StringAttribute(v));
    for (const auto& [k, v] : attrs.numbers) {
      if (v.size() == 1) header.insert(k, Imf::DoubleAttribute(v[0]));
      else header.insert(k, Imf::FloatVectorAttribute(std::vector<float>(v.begin(), v.end())));
    }
    impl_->os = std::make_unique<StdioOStream>(impl_->out.file(), impl_->out.temp_path());
    impl_->file = std::make_unique<Imf::OutputFile>(*impl_->os, header);
  } catch (const std::exception& e) {
    write_fail(path, e.what());
  }
}

ExrStream::~ExrStream() = default;

void ExrStream::write_row(const float* interleaved) {
  Impl& m = *impl_;
  if (m.row >= m.height) write_fail(m.path, "more rows than the image height");
  try {
    // yStride 0: every scanline reads this one row.
    const std::size_t n = m.channels.size();
    Imf::FrameBuffer fb;
    for (std::size_t c = 0; c < n; ++c)
      fb.insert(m.channels[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(interleaved + c)),
                                          n * sizeof(float), 0));
    m.file->setFrameBuffer(fb);
    m.file->writePixels(1);
  } catch (const std::exception& e) {
    write_fail(m.path, e.what());
  }
  ++m.row;
}

void ExrStream::commit() {
  Impl& m = *impl_;
  if (m.row != m.height) write_fail(m.path, "fewer rows than the image height");
  try {
    m.file.reset();  // writes the offset table; errors surface in commit()
  } catch (const std::exception& e) {
    write_fail(m.path, e.what());
  }
  m.out.commit();
}

ExrImage read_exr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    ExrImage img;
    img.width = dw.max.x - dw.min.x + 1;
    img.height = dw.max.y - dw.min.y + 1;
    const std::size_t npix =
        static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
    const Imf::ChannelList& cl = file.header().channels();
    for (auto it = cl.begin(); it != cl.end(); ++it) {
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1)
        throw std::runtime_error(std::string("channel \"") + it.name() +
                                 "\" is subsampled (not supported)");
      img.channels.push_back({it.name(), std::vector<float>(npix, 0.0f)});
    }
    Imf::FrameBuffer fb;
    for (auto& c : img.channels)
      fb.insert(c.name, Imf::Slice::Make(Imf::FLOAT, c.data.data(), dw));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return img;
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot read " + path + ": " + e.what());
  }
}

}  // namespace tof
