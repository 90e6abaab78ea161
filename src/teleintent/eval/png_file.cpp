#include "teleintent/eval/png_file.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <vector>

#include "teleintent/core/error.h"

namespace teleintent::eval {

void write_png(const std::string& path, const cv::Mat& img) {
  // imencode, not imwrite: imwrite's own file writes and close go unchecked,
  // and it cannot write to a temporary that a signal would clean up.
  std::vector<unsigned char> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(".png", img, bytes);
  } catch (const cv::Exception& e) {
    throw IoError(path + ": cannot encode the image as PNG: " + e.msg);
  }
  if (!ok || bytes.empty()) throw IoError(path + ": cannot encode the image as PNG");
  write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace teleintent::eval
