// Every frame of a result as one movie: an animated PNG (APNG, which browsers and most image
// viewers play; assembled here from cairo's PNG frames) or, when Debian's ffmpeg is on PATH, an
// MP4 (H.264) by piping the same frames to it.
#pragma once

#include <functional>
#include <string>

#include "results/picture.hpp"
#include "results/snapshot.hpp"

namespace colony::results {

struct MovieOptions {
  PictureOptions picture;
  double fps = 8;
  int first = 0, last = -1;  // frame range (last -1: the last frame)
};

// Writes `path` (.png or .apng: APNG; .mp4: ffmpeg) atomically. on_frame(k, n) after each
// frame. Throws std::runtime_error with the reason (no ffmpeg for .mp4, a write that failed).
void write_movie(const ResultFile& file, const MovieOptions& opt, const std::string& path,
                 const std::function<void(int, int)>& on_frame = {});

// True when an `ffmpeg` executable is on PATH.
bool have_ffmpeg();

}  // namespace colony::results
