// A CSV table's rows as text, each cell as Python's "%.<p>g" / "%.<p>e" / "%.<p>f" / "%d" % value
// gives it: the writer of rover_sim.run_files.write_csv (rover_sim/tables/__init__.py calls it
// through ctypes), about three times faster than Python's formatting and byte for byte the same.
//
// std::to_chars with a precision converts "as if by std::printf in the C locale" (C++17
// [charconv.to.chars]); libstdc++ (GCC >= 11) does it with Ryu printf, exactly: the decimal of
// the double's exact binary value, correctly rounded, ties to even, as Python's own dtoa does.
// It never reads the locale (printf would: a LC_NUMERIC of "de_DE" writes "0,5"). Python writes
// every NaN as "nan" whatever its sign bit; to_chars would write "-nan", so NaN is written here.
//
// The text may also be read back as it is written: each cell parsed by std::from_chars (correctly
// rounded, as numpy.loadtxt's PyOS_string_to_double is), so a caller has the values a reader of
// the file would have without reading it.

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <system_error>

namespace {

// A column's kind (the Python side converts every column to one of these).
enum Kind : int { kFloat64 = 0, kInt64 = 1 };

// One float cell at p (room for it checked by the caller's row bound); nullptr if to_chars
// failed, which the bound rules out.
char *float_cell(char *p, char *end, double value, char conversion, int precision) {
  if (std::isnan(value)) {
    std::memcpy(p, "nan", 3);
    return p + 3;
  }
  std::chars_format format = conversion == 'e'   ? std::chars_format::scientific
                             : conversion == 'f' ? std::chars_format::fixed
                                                 : std::chars_format::general;
  std::to_chars_result r = std::to_chars(p, end, value, format, precision);
  return r.ec == std::errc() ? r.ptr : nullptr;
}

// One cell of column c, row i at p, and (with parsed) its value as read back from that text.
char *cell(char *p, char *end, const void *column, int kind, char conversion, int precision,
           long i, double *parsed) {
  if (kind == kInt64) {
    int64_t value = static_cast<const int64_t *>(column)[i];
    std::to_chars_result r = std::to_chars(p, end, value);
    if (r.ec != std::errc()) return nullptr;
    if (parsed) parsed[i] = static_cast<double>(value);  // correctly rounded, as its decimal
    return r.ptr;
  }
  double value = static_cast<const double *>(column)[i];
  char *q = float_cell(p, end, value, conversion, precision);
  if (q && parsed) {
    std::from_chars_result r = std::from_chars(p, q, parsed[i]);
    if (r.ptr != q) return nullptr;
    // A text rounded past the largest double reads as an infinity, one rounded below the
    // smallest as zero, each of its sign (Python's strtod: "2e+308" is inf, "-2e-324" -0.0);
    // from_chars says out of range and leaves the value to us.
    if (r.ec == std::errc::result_out_of_range)
      parsed[i] = std::copysign(std::fabs(value) > 1.0 ? HUGE_VAL : 0.0, value);
    else if (r.ec != std::errc())
      return nullptr;
  }
  return q;
}

}  // namespace

// Rows row0, row0 + 1, ... of the table (ncols columns of nrows values; kinds[c] a Kind,
// conversions[c] one of 'g', 'e', 'f' ('d' for an int64 column), precisions[c] its precision),
// written into buf as "cell,cell,...\n" while a row of at most row_bound bytes still fits in its
// capacity. Returns the bytes written, with *next_row the first row not written; -1 if a cell
// could not be written (the caller then formats the table itself). parsed: null, or per column
// null or an array of nrows doubles that gets each written cell's value read back.
extern "C" long rover_tables_format(int ncols, const void *const *columns, const int *kinds,
                                    const char *conversions, const int *precisions, long row0,
                                    long nrows, char *buf, long capacity, long row_bound,
                                    long *next_row, double *const *parsed) {
  char *p = buf, *end = buf + capacity;
  long i = row0;
  for (; i < nrows && end - p >= row_bound; i++) {
    for (int c = 0; c < ncols; c++) {
      if (c > 0) *p++ = ',';
      p = cell(p, end, columns[c], kinds[c], conversions[c], precisions[c], i,
               parsed ? parsed[c] : nullptr);
      if (!p) return -1;
    }
    *p++ = '\n';
  }
  *next_row = i;
  return p - buf;
}
