//! Models handed to other runtimes: the ONNX graph for game engines, with the protobuf
//! messages it is written in.

pub mod onnx;
pub mod onnx_proto;
