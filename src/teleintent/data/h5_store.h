// Reader and writer for HDF5 episode schema v1 (BRIEF §2), on the HDF5 C++ API.
//
// Reading accepts any conforming writer: variable- or fixed-length string
// attributes, float32 or float64 floating-point datasets, any chunking or
// filters, extra datasets and attributes (ignored), any episode names. Every
// violation is a DataError whose one-line message names the file, the episode
// and the dataset or attribute. Writing validates everything first, writes to
// a temporary name in the target folder and renames it into place, so an
// existing file is never clobbered by a failed run. Files the project writes
// are byte-identical for identical content (object time tracking disabled).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::data {

class EpisodeReader {
 public:
  // Opens and checks the root attributes, the episode list and the splits,
  // first in a forked child (data/isolated_read.h): a file that crashes
  // libhdf5 is one error line.
  explicit EpisodeReader(const std::string& path);
  ~EpisodeReader();
  EpisodeReader(EpisodeReader&&) noexcept;

  const std::string& path() const { return path_; }
  const FileInfo& info() const { return info_; }
  const std::vector<std::string>& names() const { return names_; }
  const Splits& splits() const { return splits_; }

  // Reads and validates one episode. `with_images=false` skips depth/mask.
  Episode read(const std::string& name, bool with_images = true) const;
  std::vector<Episode> read_all(bool with_images = true) const;

 private:
  friend Dataset read_dataset(const std::string& path, bool with_images);  // declared below
  EpisodeReader(const std::string& path, bool isolate);  // isolate = false: the caller read it in a child
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  FileInfo info_;
  std::vector<std::string> names_;
  Splits splits_;
};

// The whole file, read first in a forked child (data/isolated_read.h).
Dataset read_dataset(const std::string& path, bool with_images = true);

struct WriteOptions {
  int gzip_level = 4;  // for depth/mask (chunked (1,H,W))
  int threads = 1;     // image chunks are compressed in parallel, then written as raw chunks
};

// Validates the whole dataset, then writes it atomically to `path`.
void write_dataset(const std::string& path, const Dataset& ds, const WriteOptions& opt = {});
// Whether a write_dataset of this process failed inside HDF5 (e.g. a full
// disk): the library is then left with a half-closed file that crashes its
// exit handler, so the CLI ends with _Exit.
bool hdf5_write_failed();

}  // namespace teleintent::data
