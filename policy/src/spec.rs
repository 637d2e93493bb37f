//! Policies named by a string, as `--policy`, recordings, reports and Python name them:
//! a built-in name (`scripted`, `noop`, `random`), `onnx:PATH[,KEY=VALUE...]` or
//! `ws://HOST:PORT[,KEY=VALUE...]`.

use std::path::PathBuf;
use std::sync::Arc;

use crate::chunk::ChunkSpec;
use crate::remote::{RemoteOptions, RemoteServer};
use crate::{built_in, Policy, BUILT_IN};

/// Why a named policy could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The name is no policy kind.
    #[error("unknown policy `{0}`: expected one of {known}, onnx:PATH or ws://HOST:PORT", known = BUILT_IN.join(", "))]
    Unknown(String),
    /// An option of the name is malformed.
    #[error("policy `{spec}`: {message}")]
    Option {
        /// The name as given.
        spec: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// The model file does not load.
    #[error("{}: the model does not load: {reason}", path.display())]
    Model {
        /// The model file.
        path: PathBuf,
        /// tract's reason.
        reason: String,
    },
    /// The model's inputs or outputs are outside the contract (docs/policies.md).
    #[error("{}: {message}", path.display())]
    Contract {
        /// The model file.
        path: PathBuf,
        /// Which input or output, and what was expected.
        message: String,
    },
    /// The embeddings file is malformed.
    #[error("{}: {message}", path.display())]
    Embeddings {
        /// The embeddings file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The policy server could not be reached or does not speak the protocol.
    #[error("{url}: {message}")]
    Remote {
        /// The server's URL.
        url: String,
        /// What went wrong.
        message: String,
    },
    /// This build has no ONNX runtime.
    #[error("policy `{0}`: this build of playtable has no ONNX runtime (built without the `onnx` feature)")]
    NoOnnx(String),
}

/// Options of an `onnx:` policy: `onnx:PATH[,action_type=T][,execute=N][,embeddings=FILE]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OnnxOptions {
    /// The model file.
    pub path: PathBuf,
    /// The action type of the output (overrides the model's `playtable.action_type`
    /// metadata; default `cartesian_rel`).
    pub action_type: Option<String>,
    /// Actions of each chunk executed before the model is asked again (overrides the
    /// model's `playtable.execute` metadata; default: the whole chunk).
    pub execute: Option<usize>,
    /// Instruction embeddings (JSON: task name or instruction → vector), for a model with an
    /// `instruction_embedding` input.
    pub embeddings: Option<PathBuf>,
}

/// A policy kind, parsed from its name.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySpec {
    /// A built-in policy.
    BuiltIn(String),
    /// An ONNX model run in-process.
    Onnx(OnnxOptions),
    /// A policy server speaking openpi's websocket protocol.
    Remote(RemoteOptions),
}

/// `KEY=VALUE` options after a policy name's head.
type Options<'a> = Vec<(&'a str, &'a str)>;

/// `HEAD,KEY=VALUE,...` split into the head and the options.
fn split_options(rest: &str) -> Result<(&str, Options<'_>), String> {
    let mut parts = rest.split(',');
    let head = parts.next().unwrap_or_default();
    let options = parts
        .map(|part| {
            part.split_once('=')
                .ok_or_else(|| format!("`{part}`: expected KEY=VALUE after the path"))
        })
        .collect::<Result<_, _>>()?;
    Ok((head, options))
}

fn parse_execute(value: &str) -> Result<usize, String> {
    value
        .parse()
        .ok()
        .filter(|n| *n > 0)
        .ok_or_else(|| format!("execute={value}: expected a whole number of at least 1"))
}

impl PolicySpec {
    /// Parses a policy name.
    pub fn parse(spec: &str) -> Result<PolicySpec, LoadError> {
        let option_err = |message: String| LoadError::Option {
            spec: spec.to_string(),
            message,
        };
        if let Some(rest) = spec.strip_prefix("onnx:") {
            let (path, options) = split_options(rest).map_err(option_err)?;
            if path.is_empty() {
                return Err(option_err("expected onnx:PATH to a .onnx file".into()));
            }
            let mut onnx = OnnxOptions {
                path: PathBuf::from(path),
                action_type: None,
                execute: None,
                embeddings: None,
            };
            for (key, value) in options {
                match key {
                    "action_type" => {
                        ChunkSpec::action_type(value).map_err(option_err)?;
                        onnx.action_type = Some(value.to_string())
                    }
                    "execute" => onnx.execute = Some(parse_execute(value).map_err(option_err)?),
                    "embeddings" => onnx.embeddings = Some(PathBuf::from(value)),
                    other => {
                        return Err(option_err(format!(
                            "unknown option `{other}`: expected action_type, execute or embeddings"
                        )))
                    }
                }
            }
            return Ok(PolicySpec::Onnx(onnx));
        }
        if spec.starts_with("ws://") || spec.starts_with("wss://") {
            let (url, options) = split_options(spec).map_err(option_err)?;
            let mut remote = RemoteOptions::new(url);
            for (key, value) in options {
                remote.set(key, value).map_err(option_err)?;
            }
            return Ok(PolicySpec::Remote(remote));
        }
        if BUILT_IN.contains(&spec) {
            return Ok(PolicySpec::BuiltIn(spec.to_string()));
        }
        Err(LoadError::Unknown(spec.to_string()))
    }

    /// Loads what the policy needs once per run (an ONNX model is read, checked and
    /// optimized here, so a bad model fails before the first chain).
    pub fn load(&self) -> Result<PolicyMaker, LoadError> {
        let kind = match self {
            PolicySpec::BuiltIn(name) => Kind::BuiltIn(name.clone()),
            #[cfg(feature = "onnx")]
            PolicySpec::Onnx(options) => {
                Kind::Onnx(Arc::new(crate::onnx::OnnxModel::load(options)?))
            }
            #[cfg(not(feature = "onnx"))]
            PolicySpec::Onnx(options) => {
                return Err(LoadError::NoOnnx(options.path.display().to_string()))
            }
            PolicySpec::Remote(options) => Kind::Remote(Arc::new(RemoteServer::connect(options)?)),
        };
        Ok(PolicyMaker { kind })
    }
}

#[derive(Debug)]
enum Kind {
    BuiltIn(String),
    Remote(Arc<RemoteServer>),
    #[cfg(feature = "onnx")]
    Onnx(Arc<crate::onnx::OnnxModel>),
}

/// Makes one policy per chain from what [`PolicySpec::load`] loaded; shared by the workers.
#[derive(Debug)]
pub struct PolicyMaker {
    kind: Kind,
}

impl PolicyMaker {
    /// Loads a policy by name ([`PolicySpec::parse`] then [`PolicySpec::load`]).
    pub fn named(spec: &str) -> Result<PolicyMaker, LoadError> {
        PolicySpec::parse(spec)?.load()
    }

    /// A hash of the policy's files (an ONNX model and its embeddings file), for runs to
    /// tell a changed model from the one they started with; `None` for built-in policies.
    pub fn content_hash(&self) -> Option<String> {
        match &self.kind {
            Kind::BuiltIn(_) => None,
            #[cfg(feature = "onnx")]
            Kind::Onnx(model) => Some(model.content_hash().to_string()),
            // What a server runs is its own: nothing here can hash it.
            Kind::Remote(_) => None,
        }
    }

    /// The instruction sets of the kernels tract runs an ONNX policy with
    /// ([`crate::kernels::kernel_isa`]); `None` for other policies.
    pub fn kernels(&self) -> Option<String> {
        match &self.kind {
            #[cfg(feature = "onnx")]
            Kind::Onnx(_) => crate::kernels::kernel_isa().ok(),
            _ => None,
        }
    }

    /// Whether the policy looks at camera images.
    pub fn needs_images(&self) -> bool {
        match &self.kind {
            Kind::BuiltIn(name) => built_in(name, 0).is_some_and(|p| p.needs_images()),
            #[cfg(feature = "onnx")]
            Kind::Onnx(model) => model.needs_images(),
            Kind::Remote(server) => server.needs_images(),
        }
    }

    /// A chain's policy; `seed` seeds the ones that draw random numbers.
    pub fn make(&self, seed: u64) -> Box<dyn Policy> {
        match &self.kind {
            Kind::BuiltIn(name) => {
                built_in(name, seed).unwrap_or_else(|| Box::new(crate::Noop) as Box<dyn Policy>)
            }
            #[cfg(feature = "onnx")]
            Kind::Onnx(model) => Box::new(model.policy()),
            Kind::Remote(server) => Box::new(server.policy()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse() {
        assert_eq!(
            PolicySpec::parse("scripted").unwrap(),
            PolicySpec::BuiltIn("scripted".into())
        );
        let PolicySpec::Onnx(o) =
            PolicySpec::parse("onnx:m.onnx,execute=4,action_type=joint_abs,embeddings=e.json")
                .unwrap()
        else {
            panic!("not onnx")
        };
        assert_eq!(o.path, PathBuf::from("m.onnx"));
        assert_eq!(o.execute, Some(4));
        assert_eq!(o.action_type.as_deref(), Some("joint_abs"));
        assert_eq!(o.embeddings, Some(PathBuf::from("e.json")));
        let PolicySpec::Remote(r) = PolicySpec::parse(
            "ws://localhost:8000,send=rgb_static+prompt,key.rgb_static=observation/image,resize=224x224,timeout=2.5",
        )
        .unwrap() else {
            panic!("not remote")
        };
        assert_eq!(r.url, "ws://localhost:8000");
        assert_eq!(r.send, vec!["rgb_static", "prompt"]);
        assert_eq!(
            r.rename,
            vec![("rgb_static".to_string(), "observation/image".to_string())]
        );
        assert_eq!(r.resize, Some((224, 224)));
        assert_eq!(r.timeout, std::time::Duration::from_millis(2500));
    }

    #[test]
    fn bad_names_say_what_was_expected() {
        let msg = |s: &str| PolicySpec::parse(s).unwrap_err().to_string();
        assert!(
            msg("scriptd").contains("expected one of scripted"),
            "{}",
            msg("scriptd")
        );
        assert!(msg("onnx:").contains("expected onnx:PATH"));
        assert!(msg("onnx:m.onnx,execute=0").contains("at least 1"));
        assert!(msg("onnx:m.onnx,speed=3").contains("unknown option `speed`"));
        assert!(msg("onnx:m.onnx,execute").contains("KEY=VALUE"));
        assert!(msg("ws://h:1,send=rgb_top").contains("`rgb_top` is not an observation entry"));
        assert!(msg("ws://h:1,resize=big").contains("expected WIDTHxHEIGHT"));
        assert!(msg("ws://h:1,timeout=-1").contains("expected seconds"));
    }
}
