//! A minimal protobuf writer for the ONNX messages the tests use (no onnx package needed): tests
//! write their tiny models by hand.
#![allow(dead_code)]

/// ONNX Runtime must be there (scripts/test.sh sets AFFGRASP_VENV): a test that needs it fails
/// rather than passing without having run.
pub fn require_runtime() {
    if let Err(e) = affgrasp_core::onnx_runtime::onnx_runtime_library() {
        panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)");
    }
}

pub fn varint(mut v: u64, out: &mut Vec<u8>) {
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}
pub fn key(field: u32, wire: u32, out: &mut Vec<u8>) {
    varint(((field << 3) | wire) as u64, out);
}
pub fn int(field: u32, v: i64, out: &mut Vec<u8>) {
    key(field, 0, out);
    varint(v as u64, out);
}
pub fn bytes(field: u32, b: &[u8], out: &mut Vec<u8>) {
    key(field, 2, out);
    varint(b.len() as u64, out);
    out.extend_from_slice(b);
}
pub fn string(field: u32, s: &str, out: &mut Vec<u8>) {
    bytes(field, s.as_bytes(), out);
}

/// dims: Some(n) fixed, None symbolic
pub fn value_info(name: &str, elem: i64, dims: &[Option<i64>]) -> Vec<u8> {
    let mut shape = Vec::new();
    for (i, d) in dims.iter().enumerate() {
        let mut dim = Vec::new();
        match d {
            Some(v) => int(1, *v, &mut dim),
            None => string(2, &format!("d{i}"), &mut dim),
        }
        bytes(1, &dim, &mut shape);
    }
    let mut tensor = Vec::new();
    int(1, elem, &mut tensor);
    bytes(2, &shape, &mut tensor);
    let mut ty = Vec::new();
    bytes(1, &tensor, &mut ty);
    let mut vi = Vec::new();
    string(1, name, &mut vi);
    bytes(2, &ty, &mut vi);
    vi
}
pub fn tensor_f32(name: &str, dims: &[i64], data: &[f32]) -> Vec<u8> {
    let mut t = Vec::new();
    for d in dims {
        int(1, *d, &mut t);
    }
    int(2, 1, &mut t);
    string(8, name, &mut t);
    let raw: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    bytes(9, &raw, &mut t);
    t
}
pub fn tensor_i64(name: &str, dims: &[i64], data: &[i64]) -> Vec<u8> {
    let mut t = Vec::new();
    for d in dims {
        int(1, *d, &mut t);
    }
    int(2, 7, &mut t);
    string(8, name, &mut t);
    let raw: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    bytes(9, &raw, &mut t);
    t
}
pub fn attr_ints(name: &str, v: &[i64]) -> Vec<u8> {
    let mut a = Vec::new();
    string(1, name, &mut a);
    for x in v {
        int(8, *x, &mut a);
    }
    int(20, 7, &mut a);
    a
}
pub fn attr_int(name: &str, v: i64) -> Vec<u8> {
    let mut a = Vec::new();
    string(1, name, &mut a);
    int(3, v, &mut a);
    int(20, 2, &mut a);
    a
}
pub fn node(op: &str, inputs: &[&str], outputs: &[&str], attrs: &[Vec<u8>]) -> Vec<u8> {
    let mut n = Vec::new();
    for i in inputs {
        string(1, i, &mut n);
    }
    for o in outputs {
        string(2, o, &mut n);
    }
    string(3, &format!("{op}_{}", outputs[0]), &mut n);
    string(4, op, &mut n);
    for a in attrs {
        bytes(5, a, &mut n);
    }
    n
}
pub fn model(
    nodes: &[Vec<u8>],
    inits: &[Vec<u8>],
    inputs: &[Vec<u8>],
    outputs: &[Vec<u8>],
) -> Vec<u8> {
    let mut g = Vec::new();
    for n in nodes {
        bytes(1, n, &mut g);
    }
    string(2, "tiny", &mut g);
    for t in inits {
        bytes(5, t, &mut g);
    }
    for i in inputs {
        bytes(11, i, &mut g);
    }
    for o in outputs {
        bytes(12, o, &mut g);
    }
    let mut m = Vec::new();
    int(1, 8, &mut m);
    string(2, "egovideo_labels-test", &mut m);
    bytes(7, &g, &mut m);
    let mut op = Vec::new();
    string(1, "", &mut op);
    int(2, 17, &mut op);
    bytes(8, &op, &mut m);
    m
}
