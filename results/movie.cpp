#include "results/movie.hpp"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace colony::results {

namespace {

struct Chunk {
  std::string type, data;
};

std::uint32_t be32(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return (std::uint32_t{u[0]} << 24) | (std::uint32_t{u[1]} << 16) | (std::uint32_t{u[2]} << 8) | u[3];
}

void put32(std::string& s, std::uint32_t v) {
  s.push_back(static_cast<char>(v >> 24));
  s.push_back(static_cast<char>(v >> 16));
  s.push_back(static_cast<char>(v >> 8));
  s.push_back(static_cast<char>(v));
}

void put16(std::string& s, std::uint16_t v) {
  s.push_back(static_cast<char>(v >> 8));
  s.push_back(static_cast<char>(v));
}

// The chunks of a PNG (cairo's own output: trusted, but checked for the signature and lengths).
std::vector<Chunk> chunks(const std::string& png) {
  static const char sig[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  if (png.size() < 8 || std::memcmp(png.data(), sig, 8) != 0) throw std::runtime_error("not a PNG");
  std::vector<Chunk> out;
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const std::uint32_t n = be32(png.data() + at);
    if (at + 12 + n > png.size()) throw std::runtime_error("truncated PNG chunk");
    out.push_back({png.substr(at + 4, 4), png.substr(at + 8, n)});
    at += 12 + n;
  }
  return out;
}

void write_chunk(std::ostream& o, const std::string& type, const std::string& data) {
  std::string b;
  put32(b, static_cast<std::uint32_t>(data.size()));
  b += type;
  b += data;
  uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(type.data()), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size()));
  put32(b, static_cast<std::uint32_t>(crc));
  o.write(b.data(), static_cast<std::streamsize>(b.size()));
}

// The view of each frame: one size for all. The strip's follows its front (each frame's own
// top, the tallest frame's height); the other scenes hold the whole colony of every frame.
std::vector<View> movie_views(const ResultFile& f, int first, int last) {
  std::vector<View> views;
  for (int k = first; k <= last; ++k) views.push_back(fit_view(f.info(), f.snapshot(k)));
  if (f.info().scene == "strip2d") {
    double h = 0;
    for (const View& v : views) h = std::max(h, v.height());
    for (View& v : views) v.y_lo = v.y_hi - h;
  } else {
    const View u = union_view(views);
    for (View& v : views) v = u;
  }
  return views;
}

}  // namespace

bool have_ffmpeg() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    if (!dir.empty() && ::access((dir + "/ffmpeg").c_str(), X_OK) == 0) return true;
  return false;
}

void write_movie(const ResultFile& file, const MovieOptions& opt, const std::string& path,
                 const std::function<void(int, int)>& on_frame) {
  const int n = file.frames();
  if (n == 0) throw std::runtime_error("the result has no snapshots to make a movie of");
  const int first = std::clamp(opt.first, 0, n - 1);
  const int last = opt.last < 0 ? n - 1 : std::clamp(opt.last, first, n - 1);
  const std::vector<View> views = movie_views(file, first, last);
  PictureOptions pic = opt.picture;
  const std::string ext = std::filesystem::path(path).extension().string();
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int count = last - first + 1;
  const int delay_ms = static_cast<int>(std::lround(1000.0 / std::max(0.1, opt.fps)));

  if (ext == ".mp4") {
    if (!have_ffmpeg()) throw std::runtime_error("an .mp4 needs ffmpeg on PATH (Debian: apt install ffmpeg); write .png for an animated PNG");
    // Even dimensions for yuv420p; frames arrive as PNGs on stdin.
    const std::string cmd = "ffmpeg -loglevel error -y -f image2pipe -c:v png -framerate " + std::to_string(opt.fps) +
                            " -i - -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2:color=white' -c:v libx264 -pix_fmt yuv420p "
                            "-movflags +faststart -f mp4 '" + tmp + "'";
    FILE* pipe = ::popen(cmd.c_str(), "w");
    if (!pipe) throw std::runtime_error("cannot start ffmpeg");
    for (int k = first; k <= last; ++k) {
      pic.view = &views[static_cast<std::size_t>(k - first)];
      const std::string png = render(file.info(), file.snapshot(k), pic, ImageFormat::Png);
      if (std::fwrite(png.data(), 1, png.size(), pipe) != png.size()) break;
      if (on_frame) on_frame(k - first + 1, count);
    }
    if (::pclose(pipe) != 0) {
      std::filesystem::remove(tmp);
      throw std::runtime_error("ffmpeg failed to write " + path);
    }
  } else if (ext == ".png" || ext == ".apng") {
    std::ofstream o(tmp, std::ios::binary);
    int seq = 0;
    std::string ihdr;
    for (int k = first; k <= last; ++k) {
      pic.view = &views[static_cast<std::size_t>(k - first)];
      const std::string png = render(file.info(), file.snapshot(k), pic, ImageFormat::Png);
      const auto cs = chunks(png);
      if (cs.empty() || cs[0].type != "IHDR") throw std::runtime_error("PNG without IHDR");
      if (k == first) {
        ihdr = cs[0].data;
        o.write("\x89PNG\r\n\x1a\n", 8);
        write_chunk(o, "IHDR", ihdr);
        std::string actl;
        put32(actl, static_cast<std::uint32_t>(count));
        put32(actl, 0);  // loop forever
        write_chunk(o, "acTL", actl);
      } else if (cs[0].data.substr(0, 8) != ihdr.substr(0, 8)) {
        throw std::runtime_error("frame " + std::to_string(k) + " has another size than the first");
      }
      std::string fctl;
      put32(fctl, static_cast<std::uint32_t>(seq++));
      fctl += ihdr.substr(0, 8);  // width, height
      put32(fctl, 0);             // x offset
      put32(fctl, 0);             // y offset
      put16(fctl, static_cast<std::uint16_t>(delay_ms));
      put16(fctl, 1000);
      fctl.push_back(0);  // dispose: none
      fctl.push_back(0);  // blend: source
      write_chunk(o, "fcTL", fctl);
      for (const Chunk& c : cs) {
        if (c.type != "IDAT") continue;
        if (k == first) {
          write_chunk(o, "IDAT", c.data);
        } else {
          std::string fdat;
          put32(fdat, static_cast<std::uint32_t>(seq++));
          fdat += c.data;
          write_chunk(o, "fdAT", fdat);
        }
      }
      if (on_frame) on_frame(k - first + 1, count);
    }
    write_chunk(o, "IEND", "");
    o.flush();
    if (!o) {
      std::filesystem::remove(tmp);
      throw std::runtime_error("cannot write " + path);
    }
  } else {
    throw std::runtime_error("a movie is .png (animated PNG) or .mp4 (got \"" + ext + "\")");
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace colony::results
