//! openpi's message encoding: msgpack maps whose numpy arrays are maps
//! `{b"__ndarray__": true, b"data": bytes, b"dtype": "<f4", b"shape": [..]}` (openpi-client's
//! `msgpack_numpy`, so servers written against it read playtable's requests unchanged).

use rmpv::Value;

/// An array to send: its numpy dtype string, shape and little-endian bytes.
pub struct Array {
    /// numpy's dtype string: `|u1`, `<f4`.
    pub dtype: &'static str,
    /// Shape.
    pub shape: Vec<usize>,
    /// Raw bytes, C order.
    pub data: Vec<u8>,
}

impl Array {
    /// An f32 array.
    pub fn f32(shape: Vec<usize>, values: &[f32]) -> Array {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        Array {
            dtype: "<f4",
            shape,
            data,
        }
    }

    /// A u8 array.
    pub fn u8(shape: Vec<usize>, values: Vec<u8>) -> Array {
        Array {
            dtype: "|u1",
            shape,
            data: values,
        }
    }

    fn into_value(self) -> Value {
        Value::Map(vec![
            (Value::Binary(b"__ndarray__".to_vec()), Value::Boolean(true)),
            (Value::Binary(b"data".to_vec()), Value::Binary(self.data)),
            (Value::Binary(b"dtype".to_vec()), Value::from(self.dtype)),
            (
                Value::Binary(b"shape".to_vec()),
                Value::Array(
                    self.shape
                        .into_iter()
                        .map(|n| Value::from(n as u64))
                        .collect(),
                ),
            ),
        ])
    }
}

/// One entry of a request.
pub enum Entry {
    /// A numpy array.
    Array(Array),
    /// A string (the prompt).
    Text(String),
}

/// Encodes a request: a map from observation keys to arrays and strings.
pub fn encode(entries: Vec<(String, Entry)>) -> Vec<u8> {
    let map = entries
        .into_iter()
        .map(|(k, v)| {
            let v = match v {
                Entry::Array(a) => a.into_value(),
                Entry::Text(s) => Value::from(s),
            };
            (Value::from(k), v)
        })
        .collect();
    let mut out = Vec::new();
    // Writing to a Vec cannot fail.
    let _ = rmpv::encode::write_value(&mut out, &Value::Map(map));
    out
}

/// Decodes a message into a msgpack value, refusing deep nesting (a garbage reply must not
/// exhaust the stack).
pub fn decode(bytes: &[u8]) -> Result<Value, String> {
    let mut rd = bytes;
    let v = rmpv::decode::read_value_with_max_depth(&mut rd, 64)
        .map_err(|e| format!("not msgpack ({e})"))?;
    if !rd.is_empty() {
        return Err(format!("{} bytes after the msgpack value", rd.len()));
    }
    Ok(v)
}

/// The text of a key (str or bin, as Python's msgpack writes str and bytes keys).
fn key_text(k: &Value) -> Option<&str> {
    match k {
        Value::String(s) => s.as_str(),
        Value::Binary(b) => std::str::from_utf8(b).ok(),
        _ => None,
    }
}

/// The entry `key` of a map value.
pub fn get<'v>(map: &'v Value, key: &str) -> Option<&'v Value> {
    match map {
        Value::Map(entries) => entries
            .iter()
            .find(|(k, _)| key_text(k) == Some(key))
            .map(|(_, v)| v),
        _ => None,
    }
}

/// A numeric array read from a reply: an encoded numpy array (float or integer dtypes), a
/// nested list of numbers, or one number. Returns (shape, values).
pub fn numbers(v: &Value) -> Result<(Vec<usize>, Vec<f64>), String> {
    if get(v, "__ndarray__").is_some() {
        return ndarray(v);
    }
    match v {
        Value::Array(items) => {
            let mut shape = None;
            let mut values = Vec::new();
            for item in items {
                let (s, mut vals) = numbers(item)?;
                match &shape {
                    None => shape = Some(s),
                    Some(prev) if *prev != s => return Err("a ragged nested list".into()),
                    Some(_) => {}
                }
                values.append(&mut vals);
            }
            let mut full = vec![items.len()];
            full.extend(shape.unwrap_or_default());
            Ok((full, values))
        }
        Value::F32(x) => Ok((vec![], vec![f64::from(*x)])),
        Value::F64(x) => Ok((vec![], vec![*x])),
        Value::Integer(i) => Ok((vec![], vec![i.as_f64().unwrap_or(f64::NAN)])),
        other => Err(format!("expected numbers, got {}", kind(other))),
    }
}

fn ndarray(v: &Value) -> Result<(Vec<usize>, Vec<f64>), String> {
    let dtype = get(v, "dtype")
        .and_then(|d| match d {
            Value::String(s) => s.as_str(),
            Value::Binary(b) => std::str::from_utf8(b).ok(),
            _ => None,
        })
        .ok_or("a numpy array without a dtype")?;
    let data = match get(v, "data") {
        Some(Value::Binary(b)) => b.as_slice(),
        _ => return Err("a numpy array without data bytes".into()),
    };
    let shape: Vec<usize> = match get(v, "shape") {
        Some(Value::Array(dims)) => dims
            .iter()
            .map(|d| {
                d.as_u64()
                    .map(|n| n as usize)
                    .ok_or("a non-integer dimension")
            })
            .collect::<Result<_, _>>()?,
        _ => return Err("a numpy array without a shape".into()),
    };
    // Native byte order is little-endian on every machine playtable runs on; `=` and `<` are
    // that, `|` is for one-byte types.
    let little = dtype.starts_with('<') || dtype.starts_with('|') || dtype.starts_with('=');
    if !little {
        return Err(format!("dtype `{dtype}`: expected a little-endian type"));
    }
    let (width, read): (usize, fn(&[u8]) -> f64) = match &dtype[1..] {
        "f4" => (4, |b| {
            f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }),
        "f8" => (8, |b| {
            f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
        }),
        "f2" => (2, |b| half_to_f64(u16::from_le_bytes([b[0], b[1]]))),
        "i4" => (4, |b| {
            f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }),
        "i8" => (8, |b| {
            i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64
        }),
        other => {
            return Err(format!(
                "dtype `{other}`: expected float16/32/64 or int32/64 actions"
            ))
        }
    };
    let n: usize = shape.iter().product();
    if data.len() != n * width {
        return Err(format!(
            "a numpy array of shape {shape:?} and dtype {dtype} with {} bytes (expected {})",
            data.len(),
            n * width
        ));
    }
    Ok((shape, data.chunks_exact(width).map(read).collect()))
}

/// IEEE half precision to f64 (servers running in float16 send actions so).
fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        e => sign * (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// A value's msgpack kind, for messages.
pub fn kind(v: &Value) -> &'static str {
    match v {
        Value::Nil => "nil",
        Value::Boolean(_) => "a boolean",
        Value::Integer(_) => "an integer",
        Value::F32(_) | Value::F64(_) => "a float",
        Value::String(_) => "a string",
        Value::Binary(_) => "bytes",
        Value::Array(_) => "a list",
        Value::Map(_) => "a map",
        Value::Ext(..) => "an extension value",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_round_trip_through_the_numpy_encoding() {
        let msg = encode(vec![
            (
                "robot_obs".into(),
                Entry::Array(Array::f32(vec![2, 2], &[1.0, -2.5, 3.0, 0.125])),
            ),
            ("prompt".into(), Entry::Text("open the drawer".into())),
        ]);
        let v = decode(&msg).unwrap();
        let (shape, values) = numbers(get(&v, "robot_obs").unwrap()).unwrap();
        assert_eq!(shape, vec![2, 2]);
        assert_eq!(values, vec![1.0, -2.5, 3.0, 0.125]);
        assert_eq!(
            get(&v, "prompt").and_then(|p| p.as_str()),
            Some("open the drawer")
        );
        // The markers are bytes keys, as openpi-client's msgpack_numpy writes them.
        let arr = get(&v, "robot_obs").unwrap();
        let Value::Map(entries) = arr else { panic!() };
        assert!(entries.iter().all(|(k, _)| matches!(k, Value::Binary(_))));
    }

    #[test]
    fn replies_of_every_form_decode_or_say_why_not() {
        let list = Value::Array(vec![
            Value::Array(vec![Value::F64(0.5), Value::Integer(1.into())]),
            Value::Array(vec![Value::F32(-1.0), Value::F64(2.0)]),
        ]);
        assert_eq!(
            numbers(&list).unwrap(),
            (vec![2, 2], vec![0.5, 1.0, -1.0, 2.0])
        );
        let ragged = Value::Array(vec![
            Value::Array(vec![Value::F64(0.5)]),
            Value::Array(vec![]),
        ]);
        assert!(numbers(&ragged).unwrap_err().contains("ragged"));
        assert!(numbers(&Value::from("x")).unwrap_err().contains("a string"));
        assert_eq!(half_to_f64(0x3c00), 1.0);
        assert_eq!(half_to_f64(0xc000), -2.0);
        assert!(decode(&[0x92, 0x01]).unwrap_err().contains("not msgpack"));
        assert!(decode(&[0x91, 0x01, 0x02]).unwrap_err().contains("after"));
        // A deeply nested garbage message is refused, not a stack overflow.
        let deep = vec![0x91u8; 100_000];
        assert!(decode(&deep).is_err());
    }
}
