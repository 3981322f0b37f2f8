# The README's two commands are `make demo` and `make test`.
.PHONY: demo test rust-test bench
demo:
	cargo run --release --example paper

test: rust-test

rust-test:
	cargo test --release

bench:
	cargo bench --bench episode
