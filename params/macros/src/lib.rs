//! `#[params]`: declares each parameter of a struct once.
//!
//! ```ignore
//! #[params]
//! #[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
//! #[serde(deny_unknown_fields)]
//! pub struct HeatmapParams {
//!     /// Window length, µs.
//!     #[param(default = 5000, range = 10..=1_000_000)]
//!     pub window_us: i64,
//! }
//! ```
//!
//! From `#[param(default = EXPR)]` it writes the serde default (a hidden function), from
//! `#[param(range = LO..=HI)]` the schema's `minimum`/`maximum` (on the items of an array or
//! a list) and the check of `eventpro_params::Ranged`; `#[param(nested)]` checks a field's own
//! ranges under its name (a `#[serde(flatten)]` one's as the owner's own). `Default` is
//! implemented when every field has a default (a `#[param(default)]` or a bare
//! `#[serde(default)]`). The attribute must sit above the
//! derives, which then see the serde and schemars attributes it wrote. On a newtype it checks
//! the wrapped value's ranges.

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as Tokens};
use quote::{format_ident, quote};
use syn::parse::Parser;
use syn::punctuated::Punctuated;
use syn::{Attribute, Expr, ExprRange, Fields, Ident, ItemStruct, Meta, RangeLimits, Token, Type, parse_macro_input};

#[proc_macro_attribute]
pub fn params(args: TokenStream, input: TokenStream) -> TokenStream {
    let mut item = parse_macro_input!(input as ItemStruct);
    if !args.is_empty() {
        return syn::Error::new(Span::call_site(), "`#[params]` takes no arguments").to_compile_error().into();
    }
    match expand(&mut item) {
        Ok(extra) => quote!(#item #extra).into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// What `#[param(...)]` says of one field.
#[derive(Default)]
struct FieldParam {
    default: Option<Expr>,
    range: Option<(Expr, Expr)>,
    nested: bool,
}

fn expand(item: &mut ItemStruct) -> syn::Result<Tokens> {
    let name = item.ident.clone();
    let (impl_generics, ty_generics, where_clause) = item.generics.split_for_impl();
    let derived_default = derives_default(&item.attrs);
    let fields = match &mut item.fields {
        Fields::Named(fields) => fields,
        // A newtype's ranges are those of what it wraps.
        Fields::Unnamed(fields) if fields.unnamed.len() == 1 => {
            return Ok(quote! {
                impl #impl_generics ::eventpro_params::Ranged for #name #ty_generics #where_clause {
                    fn range_problems(&self, prefix: &str, out: &mut ::std::vec::Vec<::eventpro_params::RangeProblem>) {
                        ::eventpro_params::Ranged::range_problems(&self.0, prefix, out);
                    }
                }
            });
        }
        _ => return Err(syn::Error::new_spanned(&item.ident, "`#[params]` needs named fields or a newtype")),
    };
    let mut default_fns = Vec::new();
    let mut default_inits = Vec::new();
    let mut every_field_defaulted = true;
    let mut checks = Vec::new();
    for field in fields.named.iter_mut() {
        let ident = field.ident.clone().ok_or_else(|| syn::Error::new_spanned(&*field, "unnamed field"))?;
        let key = ident.to_string().trim_start_matches("r#").to_string();
        let param = take_param_attrs(&mut field.attrs)?;
        let ty = field.ty.clone();
        if let Some(default) = &param.default {
            let fn_name = format_ident!("__{}_default_{}", name, key);
            let fn_str = fn_name.to_string();
            field.attrs.push(syn::parse_quote!(#[serde(default = #fn_str)]));
            default_fns.push(quote! {
                #[doc(hidden)]
                #[allow(non_snake_case)]
                fn #fn_name() -> #ty { #default }
            });
            default_inits.push(quote!(#ident: #fn_name()));
        } else if has_serde_word(&field.attrs, "default") {
            default_inits.push(quote!(#ident: ::core::default::Default::default()));
        } else {
            every_field_defaulted = false;
        }
        if let Some((lo, hi)) = &param.range {
            let attr: Attribute = if is_list(&ty) {
                syn::parse_quote!(#[schemars(inner(range(min = #lo, max = #hi)))])
            } else {
                syn::parse_quote!(#[schemars(range(min = #lo, max = #hi))])
            };
            field.attrs.push(attr);
            checks.push(quote! {
                ::eventpro_params::InRange::check_in(
                    &self.#ident, &::eventpro_params::field_path(prefix, #key), (#lo) as f64, (#hi) as f64, out,
                );
            });
        }
        if param.nested {
            // A flattened struct's fields are the owner's own.
            let path =
                if has_serde_word(&field.attrs, "flatten") { quote!(prefix) } else { quote!(&::eventpro_params::field_path(prefix, #key)) };
            checks.push(quote! {
                ::eventpro_params::Ranged::range_problems(&self.#ident, #path, out);
            });
        }
    }
    let default_impl = (every_field_defaulted && !derived_default).then(|| {
        quote! {
            impl #impl_generics ::core::default::Default for #name #ty_generics #where_clause {
                fn default() -> Self {
                    #name { #(#default_inits),* }
                }
            }
        }
    });
    Ok(quote! {
        #(#default_fns)*
        #default_impl
        impl #impl_generics ::eventpro_params::Ranged for #name #ty_generics #where_clause {
            #[allow(unused_variables)]
            fn range_problems(&self, prefix: &str, out: &mut ::std::vec::Vec<::eventpro_params::RangeProblem>) {
                #(#checks)*
            }
        }
    })
}

/// Removes the `#[param(...)]` attributes from a field and reads them.
fn take_param_attrs(attrs: &mut Vec<Attribute>) -> syn::Result<FieldParam> {
    let mut param = FieldParam::default();
    let mut kept = Vec::with_capacity(attrs.len());
    for attr in attrs.drain(..) {
        if !attr.path().is_ident("param") {
            kept.push(attr);
            continue;
        }
        let items = attr.parse_args_with(Punctuated::<Meta, Token![,]>::parse_terminated)?;
        for meta in items {
            match &meta {
                Meta::NameValue(nv) if nv.path.is_ident("default") => set_once(&mut param.default, nv.value.clone(), &meta)?,
                Meta::NameValue(nv) if nv.path.is_ident("range") => set_once(&mut param.range, bounds(&nv.value)?, &meta)?,
                Meta::Path(p) if p.is_ident("nested") => param.nested = true,
                _ => return Err(syn::Error::new_spanned(&meta, "expected `default = EXPR`, `range = LO..=HI` or `nested`")),
            }
        }
    }
    *attrs = kept;
    Ok(param)
}

fn set_once<T>(slot: &mut Option<T>, value: T, meta: &Meta) -> syn::Result<()> {
    if slot.replace(value).is_some() {
        return Err(syn::Error::new_spanned(meta, "given twice"));
    }
    Ok(())
}

/// `LO..=HI`, both ends given: a range is inclusive, as every check message says.
fn bounds(expr: &Expr) -> syn::Result<(Expr, Expr)> {
    let Expr::Range(ExprRange { start: Some(lo), limits: RangeLimits::Closed(_), end: Some(hi), .. }) = expr else {
        return Err(syn::Error::new_spanned(expr, "expected an inclusive range `LO..=HI`"));
    };
    Ok(((**lo).clone(), (**hi).clone()))
}

/// `#[derive(.., Default, ..)]`: the struct's own `Default` stands.
fn derives_default(attrs: &[Attribute]) -> bool {
    attrs.iter().filter(|a| a.path().is_ident("derive")).any(|a| {
        a.parse_args_with(Punctuated::<syn::Path, Token![,]>::parse_terminated)
            .map(|paths| paths.iter().any(|p| p.segments.last().is_some_and(|s| s.ident == "Default")))
            .unwrap_or(false)
    })
}

/// `#[serde(.., word, ..)]`: e.g. a bare `default` or `flatten`.
fn has_serde_word(attrs: &[Attribute], word: &str) -> bool {
    attrs.iter().filter(|a| a.path().is_ident("serde")).any(|a| {
        let Meta::List(list) = &a.meta else { return false };
        Punctuated::<Meta, Token![,]>::parse_terminated
            .parse2(list.tokens.clone())
            .map(|items| items.iter().any(|m| matches!(m, Meta::Path(p) if p.is_ident(word))))
            .unwrap_or(false)
    })
}

/// An array, a `Vec` or an `Option` of one: its range applies to its items.
fn is_list(ty: &Type) -> bool {
    match ty {
        Type::Array(_) | Type::Slice(_) => true,
        Type::Path(p) => p.path.segments.last().is_some_and(|seg| {
            let ident: &Ident = &seg.ident;
            if ident == "Vec" {
                return true;
            }
            if ident != "Option" {
                return false;
            }
            match &seg.arguments {
                syn::PathArguments::AngleBracketed(args) => {
                    args.args.iter().any(|a| matches!(a, syn::GenericArgument::Type(inner) if is_list(inner)))
                }
                _ => false,
            }
        }),
        _ => false,
    }
}
