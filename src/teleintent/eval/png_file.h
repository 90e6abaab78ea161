// PNG images written with OpenCV (the grasp evaluation's overlays, inspect's
// frame strips), atomically like every other output.
#pragma once
#include <string>

namespace cv {
class Mat;
}

namespace teleintent::eval {

// Encodes `img` as PNG in memory and writes it with write_file_atomic
// (core/error.h): `path` is the old file or the whole new one, never a part.
// IoError naming `path` when the image cannot be encoded or written.
void write_png(const std::string& path, const cv::Mat& img);

}  // namespace teleintent::eval
