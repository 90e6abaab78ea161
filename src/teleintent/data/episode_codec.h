// A flat byte form of what read_dataset returns (FileInfo, Splits, Episode),
// for handing a file read in the isolated child (data/isolated_read.h) back to
// the parent through a pipe instead of reading the file a second time there:
// that second read cost 0.6 s for a thesis-sized pick-and-place file and 8.6 s
// for a grasp file with its images. On core/byte_codec.h; every field of the
// structs is written, including those the HDF5 schema does not store
// (has_images, labels_stored).
#pragma once
#include <string>
#include <string_view>

#include "teleintent/data/episode.h"

namespace teleintent::data {

std::string encode_header(const FileInfo& info, const Splits& splits);
void decode_header(std::string_view bytes, FileInfo& info, Splits& splits);
std::string encode_episode(const Episode& ep);
// Throws Error for bytes that are not one whole encoding (a truncated part).
Episode decode_episode(std::string_view bytes);

}  // namespace teleintent::data
