//! `cargo xtask structure`: the workspace's shape rules, checked.
//!
//! - **Short functions.** No function (free, method or trait default) in
//!   `crates/*/src` or `xtask/src` spans more than [`MAX_FN_LINES`] lines,
//!   from its `fn` keyword to its closing brace.
//! - **No import circles.** Within one crate, no module refers to another
//!   that refers back to it, directly or through others. A module's file
//!   is one node (its inline `mod tests` belongs to it); an edge is any
//!   path (`use`, type, call) that resolves to another module of the crate
//!   (`crate::`, `super::`, `self::` or a child's name). A path through a
//!   crate root's re-export (`crate::Scenario`) is an edge to the module
//!   that defines the item; an item the root defines itself is an edge to
//!   the root.
//!
//! The findings are typed data ([`Finding`]); [`check_with`] decides, and
//! [`Finding`]'s `Display` only formats.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use syn::visit::Visit;

/// The longest function allowed, in lines.
pub const MAX_FN_LINES: usize = 80;

/// One breach of the rules.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Finding {
    /// A function longer than the limit ([`MAX_FN_LINES`] by default).
    LongFunction {
        /// The file, relative to the workspace root.
        file: String,
        /// The function's name.
        name: String,
        /// Its first line.
        line: usize,
        /// Its length in lines.
        lines: usize,
    },
    /// Modules of one crate that import each other (a strongly connected
    /// component of the import graph).
    Circle {
        /// The crate's folder, relative to the workspace root.
        krate: String,
        /// The modules in the circle (`crate` is the root).
        modules: Vec<String>,
    },
    /// A source file that does not parse.
    Unparsed {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Finding::LongFunction {
                file,
                name,
                line,
                lines,
            } => write!(f, "{file}:{line}: fn {name} is {lines} lines"),
            Finding::Circle { krate, modules } => {
                write!(
                    f,
                    "{krate}: modules import each other: {}",
                    modules.join(" <-> ")
                )
            }
            Finding::Unparsed { file, message } => write!(f, "{file}: does not parse: {message}"),
        }
    }
}

/// `cargo xtask structure` flags.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct Args {
    /// The workspace to check (default: this one).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Report functions longer than this (default: the rule's 80), e.g. to
    /// find the longest.
    #[arg(long, default_value_t = MAX_FN_LINES)]
    pub max_lines: usize,
}

/// `cargo xtask structure`: print every finding; fail if there is one.
pub fn run(args: &Args) -> Result<(), String> {
    let root = args.root.clone().unwrap_or_else(crate::paths::project_root);
    let findings = check_with(&root, args.max_lines)?;
    for f in &findings {
        eprintln!("{f}");
    }
    if findings.is_empty() {
        println!(
            "structure: no function over {} lines, no import circle",
            args.max_lines
        );
        Ok(())
    } else {
        Err(format!("{} structure finding(s)", findings.len()))
    }
}

/// Every finding over the workspace's crates (`crates/*`) and `xtask`,
/// with functions reported above `max_lines`.
pub fn check_with(root: &Path, max_lines: usize) -> Result<Vec<Finding>, String> {
    let mut out = Vec::new();
    for dir in crate_dirs(root)? {
        let rel = relative(root, &dir);
        let files = rust_files(&dir.join("src"))?;
        let mut parsed = Vec::new();
        for file in files {
            let text = fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
            let name = relative(root, &file);
            match syn::parse_file(&text) {
                Ok(ast) => {
                    out.extend(long_functions(&name, &ast, max_lines));
                    parsed.push((module_path(&dir.join("src"), &file), ast));
                }
                Err(e) => out.push(Finding::Unparsed {
                    file: name,
                    message: e.to_string(),
                }),
            }
        }
        out.extend(circles(&rel, &parsed));
    }
    out.sort();
    Ok(out)
}

fn relative(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

fn crate_dirs(root: &Path) -> Result<Vec<PathBuf>, String> {
    let mut dirs = vec![root.join("xtask")];
    let crates = root.join("crates");
    let entries = fs::read_dir(&crates).map_err(|e| format!("{}: {e}", crates.display()))?;
    for e in entries.flatten() {
        if e.path().join("src").is_dir() {
            dirs.push(e.path());
        }
    }
    dirs.sort();
    Ok(dirs)
}

fn rust_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    let entries = fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p)?);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// `src/a/b.rs` and `src/a/b/mod.rs` are `["a", "b"]`; `lib.rs` and
/// `main.rs` are the root `[]`.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap_or(file);
    let mut parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod")) {
        parts.pop();
    }
    if parts.len() == 1 && matches!(parts[0].as_str(), "lib" | "main") {
        parts.clear();
    }
    parts
}

// ---------------------------------------------------------------- lengths

struct Lengths<'a> {
    file: &'a str,
    max: usize,
    out: Vec<Finding>,
}

impl Lengths<'_> {
    fn record(&mut self, name: &syn::Ident, sig: &syn::Signature, block: &syn::Block) {
        let start = sig.fn_token.span.start().line;
        let end = block.brace_token.span.close().end().line;
        let lines = end + 1 - start;
        if lines > self.max {
            self.out.push(Finding::LongFunction {
                file: self.file.to_string(),
                name: name.to_string(),
                line: start,
                lines,
            });
        }
    }
}

impl<'ast> Visit<'ast> for Lengths<'_> {
    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        self.record(&f.sig.ident, &f.sig, &f.block);
        syn::visit::visit_item_fn(self, f);
    }
    fn visit_impl_item_fn(&mut self, f: &'ast syn::ImplItemFn) {
        self.record(&f.sig.ident, &f.sig, &f.block);
        syn::visit::visit_impl_item_fn(self, f);
    }
    fn visit_trait_item_fn(&mut self, f: &'ast syn::TraitItemFn) {
        if let Some(block) = &f.default {
            self.record(&f.sig.ident, &f.sig, block);
        }
        syn::visit::visit_trait_item_fn(self, f);
    }
}

fn long_functions(file: &str, ast: &syn::File, max: usize) -> Vec<Finding> {
    let mut v = Lengths {
        file,
        max,
        out: Vec::new(),
    };
    v.visit_file(ast);
    v.out
}

// ---------------------------------------------------------------- imports

/// The paths one module file refers to, each resolved to absolute module
/// segments (not yet cut to a known module).
struct Refs {
    /// The module path of the file, plus its inline modules while inside.
    here: Vec<String>,
    /// Resolved absolute paths.
    out: Vec<Vec<String>>,
}

impl Refs {
    fn resolve(&self, segs: &[String]) -> Option<Vec<String>> {
        let first = segs.first()?;
        let mut base = match first.as_str() {
            "crate" => Vec::new(),
            "super" | "self" => self.here.clone(),
            _ => {
                // A relative path: only a child module can start it; the
                // candidate is checked against the known modules later.
                let mut p = self.here.clone();
                p.extend(segs.iter().cloned());
                return Some(p);
            }
        };
        let mut rest = segs;
        while let Some(s) = rest.first() {
            match s.as_str() {
                "crate" | "self" => {}
                "super" => {
                    base.pop();
                }
                _ => break,
            }
            rest = &rest[1..];
        }
        base.extend(rest.iter().cloned());
        Some(base)
    }

    fn push(&mut self, segs: &[String]) {
        if let Some(p) = self.resolve(segs) {
            self.out.push(p);
        }
    }

    fn use_tree(&mut self, prefix: &mut Vec<String>, tree: &syn::UseTree) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.use_tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                prefix.push(n.ident.to_string());
                self.push(prefix);
                prefix.pop();
            }
            syn::UseTree::Rename(r) => {
                prefix.push(r.ident.to_string());
                self.push(prefix);
                prefix.pop();
            }
            syn::UseTree::Glob(_) => self.push(prefix),
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.use_tree(prefix, t);
                }
            }
        }
    }
}

impl<'ast> Visit<'ast> for Refs {
    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        self.use_tree(&mut Vec::new(), &u.tree);
    }
    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segs: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
        if segs.len() > 1 {
            self.push(&segs);
        }
        syn::visit::visit_path(self, p);
    }
    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        if m.content.is_some() {
            self.here.push(m.ident.to_string());
            syn::visit::visit_item_mod(self, m);
            self.here.pop();
        }
    }
    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        // Paths inside macro calls (`format!`, `assert!`, ...): parsed
        // as expressions where they are.
        if let Ok(args) = m.parse_body_with(
            syn::punctuated::Punctuated::<syn::Expr, syn::Token![,]>::parse_terminated,
        ) {
            for e in &args {
                self.visit_expr(e);
            }
        }
        syn::visit::visit_macro(self, m);
    }
}

/// The names the root re-exports (`pub use a::b::Name`) and the module
/// each comes from.
fn root_reexports(
    root: &syn::File,
    modules: &BTreeSet<Vec<String>>,
) -> BTreeMap<String, Vec<String>> {
    let mut refs = Refs {
        here: Vec::new(),
        out: Vec::new(),
    };
    let mut map = BTreeMap::new();
    for item in &root.items {
        if let syn::Item::Use(u) = item {
            refs.out.clear();
            refs.use_tree(&mut Vec::new(), &u.tree);
            for p in &refs.out {
                if let (Some(m), Some(last)) = (owner(p, modules), p.last())
                    && !m.is_empty()
                {
                    map.insert(last.clone(), m);
                }
            }
        }
    }
    map
}

/// The longest known module that prefixes `path`.
fn owner(path: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
}

fn circles(krate: &str, parsed: &[(Vec<String>, syn::File)]) -> Vec<Finding> {
    let modules: BTreeSet<Vec<String>> = parsed.iter().map(|(m, _)| m.clone()).collect();
    let reexports = parsed
        .iter()
        .find(|(m, _)| m.is_empty())
        .map(|(_, f)| root_reexports(f, &modules))
        .unwrap_or_default();
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, ast) in parsed {
        let mut refs = Refs {
            here: m.clone(),
            out: Vec::new(),
        };
        refs.visit_file(ast);
        let edges = graph.entry(m.clone()).or_default();
        for p in refs.out {
            let target = match owner(&p, &modules) {
                // `crate::Name` where the root re-exports Name.
                Some(t) if t.is_empty() => match p.first().and_then(|n| reexports.get(n)) {
                    Some(src) => src.clone(),
                    None if p.is_empty() => continue,
                    None => t,
                },
                Some(t) => t,
                None => continue,
            };
            if &target != m {
                edges.insert(target);
            }
        }
    }
    strongly_connected(&graph)
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|c| Finding::Circle {
            krate: krate.to_string(),
            modules: c
                .iter()
                .map(|m| {
                    if m.is_empty() {
                        "crate".to_string()
                    } else {
                        m.join("::")
                    }
                })
                .collect(),
        })
        .collect()
}

/// Tarjan's strongly connected components.
fn strongly_connected(g: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        g: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on: BTreeSet<&'a Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Vec<String>) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on.insert(v);
        for w in s.g.get(v).into_iter().flatten() {
            let Some((w, _)) = s.g.get_key_value(w) else {
                continue;
            };
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low[v];
                s.low.insert(v, lv.min(lw));
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low[v];
                s.low.insert(v, lv.min(iw));
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            comp.sort();
            s.out.push(comp);
        }
    }
    let mut s = State {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in g.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> syn::File {
        syn::parse_file(src).unwrap()
    }

    fn m(s: &str) -> Vec<String> {
        if s.is_empty() {
            Vec::new()
        } else {
            s.split("::").map(str::to_string).collect()
        }
    }

    #[test]
    fn a_long_function_is_found_and_a_short_one_is_not() {
        let body = "    let x = 1;\n".repeat(MAX_FN_LINES - 2);
        let at_limit = format!("fn ok() {{\n{body}}}\n");
        assert!(long_functions("f.rs", &parse(&at_limit), MAX_FN_LINES).is_empty());
        let over = format!("impl S {{\n    fn long() {{\n{body}    let y = 2;\n    }}\n}}\n");
        assert_eq!(
            long_functions("f.rs", &parse(&over), MAX_FN_LINES),
            vec![Finding::LongFunction {
                file: "f.rs".into(),
                name: "long".into(),
                line: 2,
                lines: MAX_FN_LINES + 1
            }]
        );
    }

    #[test]
    fn two_modules_importing_each_other_are_a_circle() {
        let files = vec![
            (m(""), parse("mod a; mod b; mod c;")),
            (m("a"), parse("use crate::b::B; pub struct A;")),
            (
                m("b"),
                parse("pub struct B; fn f() -> crate::c::C { todo!() }"),
            ),
            (m("c"), parse("pub struct C; fn g(_: super::a::A) {}")),
        ];
        let found = circles("k", &files);
        assert_eq!(
            found,
            vec![Finding::Circle {
                krate: "k".into(),
                modules: vec!["a".into(), "b".into(), "c".into()]
            }]
        );
    }

    #[test]
    fn a_re_export_resolves_to_its_module_and_a_tree_is_no_circle() {
        let files = vec![
            (m(""), parse("mod a; mod b; pub use a::A; pub use b::B;")),
            (
                m("a"),
                parse("pub struct A; #[cfg(test)] mod tests { use super::*; }"),
            ),
            (
                m("b"),
                parse(
                    "pub struct B(crate::A); fn f() { let _ = format!(\"{}\", crate::a::A::X); }",
                ),
            ),
        ];
        assert!(circles("k", &files).is_empty());
        // The same, with `a` using the root's re-export of B: a circle.
        let mut back = files;
        back[1].1 = parse("pub struct A(crate::B);");
        assert_eq!(circles("k", &back).len(), 1);
    }

    #[test]
    fn an_item_of_the_root_used_by_a_module_is_a_circle_with_the_root() {
        let files = vec![
            (
                m(""),
                parse("mod a; pub fn root_fn() {} fn main() { a::go(); }"),
            ),
            (m("a"), parse("pub fn go() { crate::root_fn(); }")),
        ];
        assert_eq!(
            circles("k", &files),
            vec![Finding::Circle {
                krate: "k".into(),
                modules: vec!["crate".into(), "a".into()]
            }]
        );
    }

    #[test]
    fn module_paths_of_files() {
        let src = Path::new("/x/src");
        assert_eq!(module_path(src, Path::new("/x/src/lib.rs")), m(""));
        assert_eq!(module_path(src, Path::new("/x/src/a.rs")), m("a"));
        assert_eq!(module_path(src, Path::new("/x/src/a/mod.rs")), m("a"));
        assert_eq!(module_path(src, Path::new("/x/src/a/b.rs")), m("a::b"));
    }

    /// The workspace itself keeps the rules.
    #[test]
    fn the_workspace_keeps_its_shape() {
        let findings = check_with(&crate::paths::project_root(), MAX_FN_LINES).unwrap();
        let text: Vec<String> = findings.iter().map(ToString::to_string).collect();
        assert!(findings.is_empty(), "{}", text.join("\n"));
    }
}
