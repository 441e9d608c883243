# Sourced by the ILC five-fold benches: links into DIR the traces of floor
# folder SRC (sorted by name) that are not in fold K (trace i is in fold i % 5).
# Usage: ilc_fold_inputs SRC K DIR
ilc_fold_inputs() {
  mkdir -p "$3"
  _i=0
  for _t in "$1"/path_data_files/*.txt; do
    [ $((_i % 5)) -ne "$2" ] && ln -s "$(cd "$(dirname "$_t")" && pwd)/$(basename "$_t")" "$3/"
    _i=$((_i + 1))
  done
}
