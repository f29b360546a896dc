fn main() {
    print!("{}", shared_types::c_header::header());
}
