//! Compiles `proto/fri.proto` into Rust types (prost) when the `fri` feature is on. protox is a
//! pure-Rust protobuf compiler, so no `protoc` has to be installed.

fn main() {
    println!("cargo::rerun-if-changed=proto/fri.proto");
    #[cfg(feature = "fri")]
    {
        let descriptors =
            protox::compile(["proto/fri.proto"], ["proto"]).expect("proto/fri.proto compiles");
        prost_build::Config::new()
            .compile_fds(descriptors)
            .expect("prost generates the FRI types");
    }
}
