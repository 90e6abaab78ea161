// The CSV importer (data/csv_import.h) with the shipped column spec
// (configs/import/csv_pick_place.yaml): the input is one recorded CSV file.
#include "fuzz_util.h"
#include "teleintent/data/csv_import.h"

#ifndef TELEINTENT_SOURCE_DIR
#error "TELEINTENT_SOURCE_DIR is set by tests/fuzz/CMakeLists.txt"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const auto spec = teleintent::data::load_csv_spec(std::string(TELEINTENT_SOURCE_DIR) +
                                                           "/configs/import/csv_pick_place.yaml");
  const std::string path = teleintent::fuzz::as_file(data, size, ".csv");
  teleintent::fuzz::expect_clean([&] { (void)teleintent::data::import_csv(spec, {path}); });
  return 0;
}
